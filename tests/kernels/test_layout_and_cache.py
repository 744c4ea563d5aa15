"""The kernels' named layouts and the cache key that guards against stale compiled code."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from vsc_force.kernels import jit, layout, plant_layout
from vsc_force.kernels import step_kernels as kern

ROOT = Path(__file__).resolve().parents[2]


# ---------------------------------------------------------------- layout
def test_layout_offsets_are_contiguous_and_named_once():
    lay = layout.Layout(arrays=("f", "w"))
    n = lay.scalar("n")
    a = lay.fixed("f", "a", 3)
    b = lay.fixed("f", "b", 2)
    s_i = lay.segment("i", "codes")
    s_f = lay.segment("f", "params")
    s_w = lay.segment("w", "rows")
    t_f = lay.segment("f", "more")
    assert (n, a, b) == (0, 0, 3)
    ints, totals = lay.build({"params": 4, "more": 2, "rows": 5}, {"codes": [7, 8, 9]})
    assert ints[s_i] == lay.header_size and list(ints[ints[s_i]:ints[s_i] + 3]) == [7, 8, 9]
    assert ints[s_f] == 5 and ints[t_f] == 9 and totals["f"] == 11  # after the fixed ones
    assert ints[s_w] == 0 and totals["w"] == 5
    assert lay.slot("params") == s_f
    with pytest.raises(ValueError, match="used twice"):
        lay.scalar("n")
    with pytest.raises(ValueError, match="not segments"):
        lay.build({"nope": 1})
    with pytest.raises(ValueError, match="before the sized"):
        lay.fixed("f", "late", 1)


def test_the_kernels_layouts_have_distinct_slots():
    for lay, names in ((kern.STEP, [n for n in dir(kern) if n[:2] in ("H_", "R_")]),
                       (plant_layout.PLANT, [n for n in dir(plant_layout)
                                             if n[:2] in ("I_", "O_")])):
        module = kern if lay is kern.STEP else plant_layout
        slots = [getattr(module, n) for n in names]
        assert len(set(slots)) == len(slots) == lay.header_size


def test_padded_refuses_a_record_over_the_stride():
    assert layout.padded([1.0, 2.0], 4) == (1.0, 2.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="stride"):
        layout.padded(np.ones(17), layout.SURF_STRIDE)


# ---------------------------------------------------------------- cache key
def test_the_cache_key_changes_with_any_shared_source():
    sources = [(Path(jit.__file__).parent / name).read_bytes() for name in jit._HASHED]
    base = jit.kernel_sources_hash(sources)
    assert base == jit.kernel_sources_hash()
    for i in range(len(sources)):
        edited = list(sources)
        edited[i] = edited[i].replace(b"return", b"return ", 1) + b"\n# edit\n"
        assert jit.kernel_sources_hash(edited) != base, jit._HASHED[i]
    # moving bytes from one file to the next is a change too
    moved = [sources[0] + sources[1][:1], sources[1][1:], *sources[2:]]
    assert jit.kernel_sources_hash(moved) != base
    assert jit.kernel_cache_dir(base).name == f"numba-{base}"
    assert jit.kernel_cache_dir("0" * 16) != jit.kernel_cache_dir(base)
    assert set(jit._HASHED) >= {"primitives.py", "layout.py"}


def test_an_edited_primitive_gets_a_new_cache_directory(tmp_path):
    """A copy of the package whose primitives.py is edited caches its kernels elsewhere.

    Runs in a subprocess on a copy (so that nothing is compiled): the dispatchers'
    cache paths, fixed when numba creates them, lie under numba-<hash of the sources>.
    """
    pytest.importorskip("numba")
    import shutil

    copy = tmp_path / "pkg"
    shutil.copytree(ROOT / "vsc_force", copy / "vsc_force",
                    ignore=shutil.ignore_patterns("__pycache__"))
    script = textwrap.dedent("""
        import sys
        sys.path.insert(0, sys.argv[1])
        from vsc_force.kernels import jit, primitives, step_kernels
        primitives.ensure_compiled()   # creates the dispatchers (no compilation yet)
        step_kernels.kernel.compile()
        digest = jit.kernel_sources_hash()
        for fn in (primitives.surface_terms, step_kernels.vsc_step):
            assert f"numba-{digest}" in fn._cache._cache_path, fn._cache._cache_path
        print(digest)
    """)

    def digest() -> str:
        out = subprocess.run([sys.executable, "-c", script, str(copy)], capture_output=True,
                             text=True, check=True, env={"PATH": "", "HOME": str(tmp_path)})
        return out.stdout.strip()

    first = digest()
    primitive = copy / "vsc_force" / "kernels" / "primitives.py"
    primitive.write_text(primitive.read_text() + "\n# an edit of a shared primitive\n")
    second = digest()
    assert first != second
    assert (copy / "vsc_force" / "kernels" / "__pycache__").exists()
