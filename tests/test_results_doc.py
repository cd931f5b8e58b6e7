"""bench/RESULTS.md says only what the benchmark commands wrote: it is generated from bench/results/."""

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _make_results():
    spec = importlib.util.spec_from_file_location("make_results", ROOT / "bench" / "make_results.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_results"] = mod  # dataclasses resolve string annotations through sys.modules
    try:
        spec.loader.exec_module(mod)
    finally:
        sys.modules.pop("make_results", None)
    return mod


def test_results_doc_is_generated_from_the_bench_outputs():
    mod = _make_results()
    assert (ROOT / "bench" / "RESULTS.md").read_text() == mod.render(), "run: python bench/make_results.py"


def test_every_section_has_its_bench_output():
    mod = _make_results()
    missing = [s.source for s in mod.SECTIONS if not (ROOT / "bench" / "results" / s.source).is_file()]
    assert not missing, f"bench outputs not written: {missing}"


def test_readme_results_table_is_generated_from_the_bench_outputs():
    mod = _make_results()
    readme = (ROOT / "README.md").read_text()
    assert mod.BEGIN in readme and mod.END in readme
    assert mod.readme_with_block(readme) == readme, "run: python bench/make_results.py"
