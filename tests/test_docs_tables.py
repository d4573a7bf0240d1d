"""The docs' results tables: each is printed from a committed results file, and every
result of those files is shown somewhere (losing variants included).

The tables are rendered at build time by ``docs/_ext/results_tables.py``; these tests
run its renderers on the committed files without Sphinx and without running a model.
"""

import glob
import importlib.util
import os

import pytest

DOCS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs")


def _extension():
    path = os.path.join(DOCS, "_ext", "results_tables.py")
    spec = importlib.util.spec_from_file_location("results_tables", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


rt = _extension()

PAGES = sorted(glob.glob(os.path.join(DOCS, "*.rst")))
DIRECTIVES = [
    (os.path.basename(page), kind, options)
    for page in PAGES
    for kind, options in rt.directives_in(page)
]


def _files_of(kind, options):
    if kind == "sweep":
        return [path for _, path, _ in rt.parse_columns(options["columns"])]
    return [options[o] for o in rt.FILE_OPTIONS if o in options]


def test_the_pages_have_results_tables():
    pages = {page for page, _, _ in DIRECTIVES}
    assert {"reproduction.rst", "what_we_tried.rst"} <= pages


@pytest.mark.parametrize(
    "page, kind, options",
    DIRECTIVES,
    ids=[f"{page}:{kind}:{k}" for k, (page, kind, _) in enumerate(DIRECTIVES)],
)
def test_every_table_renders_from_its_committed_file(page, kind, options):
    header, rows, read = rt.render(kind, options, DOCS)
    assert rows
    assert all(len(row) == len(header) for row in rows)
    assert all(os.path.isfile(path) for path in read)


def test_every_results_file_is_shown():
    """Every committed results file of the reproduction and the research is the source
    of some table."""
    shown = {
        os.path.normpath(os.path.join(DOCS, path))
        for _, kind, options in DIRECTIVES
        for path in _files_of(kind, options)
    }
    committed = glob.glob(os.path.join(DOCS, "figures", "levers", "*.json*"))
    committed.append(os.path.join(DOCS, "figures", "results.json"))
    missing = sorted(
        os.path.relpath(p, DOCS) for p in committed if os.path.normpath(p) not in shown
    )
    assert not missing, f"results files in no table: {missing}"


def test_every_ablation_row_is_shown():
    measured = {r["row"] for r in rt.load(os.path.join(DOCS, "figures/levers/ablation.json"))}
    shown = set()
    for page, kind, options in DIRECTIVES:
        if kind == "ablation" and page == "what_we_tried.rst":
            shown |= {n.strip() for n in options["rows"].split(";") if n.strip()}
    assert shown == measured


def test_the_headline_shows_the_winning_row_beside_the_papers():
    [(_, _, options)] = [d for d in DIRECTIVES if d[0] == "reproduction.rst" and d[1] == "ablation"]
    _, rows, _ = rt.render("ablation", options, DOCS)
    names = [row[0] for row in rows]
    assert names[:2] == ["eulerian (paper)", "lagrangian (paper)"]
    results = rt.load(os.path.join(DOCS, options["file"]))
    learned = [r for r in results if r["rmse"] is not None and "solver" not in r["row"]]
    best = min(learned, key=lambda r: r["rmse"])["row"]
    assert best in names


def test_every_screen_record_on_the_validation_columns_is_shown():
    records = rt.load(os.path.join(DOCS, "figures/levers/flux_screen.jsonl"))
    _, rows, _ = rt.render("flux-screen", {"file": "figures/levers/flux_screen.jsonl"}, DOCS)
    validation = [r for r in records if r["split"] == "validate" and r["n_centers"] == 10_000]
    assert len(rows) == len(validation)


def test_every_sweep_file_has_every_point():
    for path in glob.glob(os.path.join(DOCS, "figures", "levers", "sensitivity_*.json")):
        assert set(rt.sweep_points(rt.load(path))) == set(rt.SWEEP_POINTS), path


def test_a_missing_row_or_file_is_an_error():
    with pytest.raises(rt.TableError, match="rows not in the results file"):
        rt.render("ablation", {"file": "figures/levers/ablation.json", "rows": "nope"}, DOCS)
    with pytest.raises(rt.TableError, match="cannot read"):
        rt.render("accuracy-speed", {"file": "figures/levers/none.json"}, DOCS)
    with pytest.raises(rt.TableError, match="unknown table"):
        rt.render("nope", {"file": "figures/results.json"}, DOCS)


def test_failures_are_named_in_the_cells():
    _, rows, _ = rt.render("sensitivity", {"file": "figures/results.json", "sweep": "dt"}, DOCS)
    results = rt.load(os.path.join(DOCS, "figures/results.json"))["sensitivity"]["dt"]
    for cell, point in zip(rows[0][1:], results, strict=True):
        assert cell.startswith("failed") == (point["rmse"] is None)


DEM_RESULTS = os.path.join(DOCS, "..", "benchmarks", "dem", "results", "benchmark_recipe.json")
DEM_BASELINES = os.path.join(DOCS, "..", "benchmarks", "dem", "results", "benchmark_baselines.json")


def test_the_dem_page_shows_every_material_column_variant_and_candidate():
    """The DEM page's tables hold every held-out column of every material, every variant
    of the recipe, and every candidate of each material's search (the losers too)."""
    results = rt.load(DEM_RESULTS)
    page = [(k, o) for p, k, o in DIRECTIVES if p == "dem.rst"]
    kinds = [k for k, _ in page]
    assert "dem-benchmark" in kinds and "dem-recipe" in kinds
    header, rows = rt.dem_benchmark(results, {"baselines": rt.load(DEM_BASELINES)})
    expected = {(m, f"{r['A']:g}") for m, res in results["materials"].items() for r in res["rows"]}
    assert {(row[0], row[1]) for row in rows} == expected
    _, recipe_rows = rt.dem_recipe(results, {})
    variants = {"default", *results.get("variants", {})}
    assert {row[0] for row in recipe_rows} == variants
    shown = {o["material"] for k, o in page if k == "dem-candidates"}
    assert shown == set(results["materials"])
    for material, result in results["materials"].items():
        _, cand = rt.dem_candidates(results, {"material": material})
        assert len(cand) == len(result["candidates"])
    # a failed candidate is named, not printed as a number
    failed = {"choice": dict(results["start"]), "score": float("inf"), "fold_rmse": [float("inf")],
              "fold_runout_error": [float("inf")]}  # fmt: skip
    fake = {"start": results["start"], "materials": {"x": {"candidates": [failed]}}}
    assert rt.dem_candidates(fake, {"material": "x"})[1][0][1] == "failed a fold"
