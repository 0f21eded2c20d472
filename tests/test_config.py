"""Run files: TOML -> run spec, one-line errors naming key and file, examples."""

import math

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import config

from cases import TINY_CORE as TINY

# SYNTHETIC quartic coefficients (the paper's fits are not public): rows
# [h_c_mm, p1, p2, p3, p4], chosen only to have one positive lobe.
SYNTHETIC_TABLE = [[1.2, -0.001, 0.02, -0.15, 0.4], [3.6, -0.002, 0.03, -0.2, 0.6]]


def write(tmp_path, text, name="case.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_tiny_maps_onto_library_objects(tmp_path):
    spec = config.load(write(tmp_path, TINY))
    assert spec.material == fp.Material(shear_modulus=0.67e6, poisson=0.5)
    assert spec.material.half_space  # thickness omitted -> half-space default
    assert spec.law == fp.BeamLaw(h_c=8e-6)
    assert spec.drive == fp.Drive(travel=4e-6, step=0.5e-6)
    assert spec.relaxation == fp.Relaxation()
    assert spec.substrate.mode == "dense"
    iface = spec.interface()
    assert (iface.top.n_sites, iface.bottom.n_sites) == (9, 36)
    assert iface.theta == pytest.approx(math.radians(5.0), rel=0, abs=1e-15)
    assert iface.lam == 1.006
    np.testing.assert_array_equal(iface.offset, [6e-6, 4e-6])


def test_integers_accepted_for_floats_and_inf_thickness(tmp_path):
    text = TINY.replace("poisson = 0.5", "poisson = 0\nthickness = inf")
    spec = config.load(write(tmp_path, text))
    assert spec.material.poisson == 0.0 and isinstance(spec.material.poisson, float)
    assert math.isinf(spec.material.thickness)


@pytest.mark.parametrize("edit, key", [
    # unknown keys
    (("[drive]", "[drive]\nspeed = 3"), "speed"),
    (("[material]", "[material]\nyoung = 1e6"), "young"),
    (('description = "tiny test case"', 'descr = "x"'), "descr"),
    (("[drive]", "[drives]\nx = 1\n[drive]"), "drives"),
    # wrong types
    (("travel = 4e-6", 'travel = "4 um"'), "travel"),
    (("top_shape = [3, 3]", "top_shape = [3.0, 3.0]"), "top_shape"),
    (("top_shape = [3, 3]", "top_shape = [3, 3, 3]"), "top_shape"),
    (("h_c = 8e-6", "h_c = true"), "h_c"),
    (("[drive]", "[relaxation]\nmax_iter = 1e5\n[drive]"), "max_iter"),
    (("[drive]", "[relaxation]\nftol = []\n[drive]"), "ftol"),
    # missing required key
    (("h_c = 8e-6", ""), "h_c"),
    (('law = "beam"', ""), "law"),
    (("top_shape = [3, 3]", ""), "top_shape"),
    # bad values (rejected by the library, re-raised with file and table)
    (("poisson = 0.5", "poisson = 0.7"), "poisson"),
    (("travel = 4e-6", "travel = -1e-6"), "travel"),
    (("h_c = 8e-6", "h_c = 20e-6"), "h_c"),
    (('law = "beam"', 'law = "spring"'), "law"),
    (("[drive]", '[substrate]\nmode = "gpu"\n[drive]'), "mode"),
    (("[drive]", '[relaxation]\nsolver = "magic"\n[drive]'), "solver"),
    (('kind = "open"', 'kind = "periodic"'), "top_shape"),
    (("[material]", "tol = 1e-3\n[material]"), "tol"),
    (("[drive]", "[output]\nsteady_window = [3e-6, 1e-6]\n[drive]"), "steady_window"),
    (("[drive]", "[output]\nsnapshot_every = -1\n[drive]"), "snapshot_every"),
])
def test_malformed_run_files_give_one_line_errors_naming_key_and_file(tmp_path, edit, key):
    old, new = edit
    assert old in TINY
    path = write(tmp_path, TINY.replace(old, new, 1))
    with pytest.raises(ValueError) as info:
        config.load(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert key in msg
    assert str(path) in msg


@pytest.mark.parametrize("table", ["geometry", "material", "contact", "drive"])
def test_missing_required_table(tmp_path, table):
    lines, skip = [], False
    for line in TINY.splitlines():
        if line.startswith("["):
            skip = line == f"[{table}]"
        if not skip:
            lines.append(line)
    path = write(tmp_path, "\n".join(lines))
    with pytest.raises(ValueError, match=rf"{path}: \[{table}\]: missing required table"):
        config.load(path)


def test_invalid_toml_is_one_line(tmp_path):
    path = write(tmp_path, TINY + "\nthis is not toml\n")
    with pytest.raises(ValueError) as info:
        config.load(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_quartic_table_inline_and_csv_relative_to_run_file(tmp_path):
    rows = "[" + ", ".join(str(r) for r in SYNTHETIC_TABLE) + "]"
    inline = TINY.replace('law = "beam"', f'law = "quartic"\ntable = {rows}')
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "fits.csv").write_text("# SYNTHETIC coefficients, for tests only\n"
                                  "h_c_mm,p1,p2,p3,p4\n"
                                  + "\n".join(",".join(map(str, r)) for r in SYNTHETIC_TABLE))
    csv_case = TINY.replace('law = "beam"', 'law = "quartic"\ntable = "fits.csv"')
    a = config.load(write(tmp_path, inline))
    b = config.load(write(sub, csv_case))
    np.testing.assert_array_equal(a.law.table, np.array(SYNTHETIC_TABLE))
    np.testing.assert_array_equal(a.law.table, b.law.table)
    assert b.referenced_files() == [sub / "fits.csv"]
    # the fingerprint covers the table file
    fp1 = config.fingerprint(b"x", b.referenced_files())
    (sub / "fits.csv").write_text("1.2,0,0,0,1\n")
    assert config.fingerprint(b"x", b.referenced_files()) != fp1


def test_quartic_missing_csv_names_the_file(tmp_path):
    text = TINY.replace('law = "beam"', 'law = "quartic"\ntable = "nope.csv"')
    with pytest.raises(ValueError, match="table.*nope.csv"):
        config.load(write(tmp_path, text))


def test_beam_keys_rejected_for_quartic(tmp_path):
    rows = "[" + ", ".join(str(r) for r in SYNTHETIC_TABLE) + "]"
    text = TINY.replace('law = "beam"', f'law = "quartic"\ntable = {rows}\nlever_arm = 1e-6')
    with pytest.raises(ValueError, match=r"\[contact\] lever_arm: unknown key"):
        config.load(write(tmp_path, text))


def test_dumps_round_trips(tmp_path):
    for name in config.example_names():
        spec = config.load(config.example_path(name))
        again = config.loads(config.dumps(spec.data))
        assert again.data == spec.data
    spec = config.load(write(tmp_path, TINY))
    assert config.loads(config.dumps(spec.data)).data == spec.data


def test_examples_exist_load_and_build():
    names = config.example_names()
    for required in ("small", "paper-theta0", "paper-theta5", "paper-theta15", "periodic",
                     "mm-5x5"):
        assert required in names
    counts = {"small": (196, 676), "paper-theta0": (1681, 3249),
              "paper-theta5": (1681, 3249), "paper-theta15": (1681, 3249),
              "mm-5x5": (1, 25), "experiment": (203 * 354, 200 * 200),
              "experiment-theta5": (233 * 369, 200 * 200)}
    for name in names:
        spec = config.load(config.example_path(name))
        assert config.example_description(name)
        if spec.geometry.kind == "open":
            iface = spec.interface()
            assert (iface.top.n_sites, iface.bottom.n_sites) == counts[name]
    mm = config.load(config.example_path("mm-5x5")).interface()
    np.testing.assert_allclose(mm.direction, [math.sqrt(0.5)] * 2)


def test_open_examples_keep_the_smaller_patch_covered():
    """During the whole travel the smaller patch stays inside the larger one."""
    for name in config.example_names():
        spec = config.load(config.example_path(name))
        if spec.geometry.kind != "open":
            continue
        iface = spec.interface()
        top_small = iface.top.area <= iface.bottom.area
        inner, outer = (iface.top, iface.bottom) if top_small else (iface.bottom, iface.top)
        sign = 1.0 if top_small else -1.0
        # box of the covering patch in its own lattice frame, widened by half a cell
        lo = outer.indices.min(axis=0) - 0.5
        hi = outer.indices.max(axis=0) + 0.5
        for y in (spec.drive.start, spec.drive.start + spec.drive.travel):
            f = outer.to_lattice(inner.positions + sign * y * iface.direction)
            assert np.all(f >= lo - 1e-9) and np.all(f <= hi + 1e-9), name


def test_periodic_example_builds_beyond_1e4_pillars():
    spec = config.load(config.example_path("periodic"))
    iface = spec.interface()
    assert iface.is_periodic
    assert iface.top.n_sites + iface.bottom.n_sites > 10_000
    assert abs(math.degrees(iface.theta) - 5.0) < 0.01
    assert spec.material.thickness == 1e-3


PERIODIC_SIZED = """
[geometry]
kind = "periodic"
theta_deg = 5.0
lam = 1.006
tol = 1e-3
{keys}

[material]
thickness = 1e-3

[contact]
law = "bending"
h_c = 8e-6

[drive]
travel = 1e-6
"""


def test_min_sites_asks_the_periodic_search_for_a_fast_cell_of_that_size(tmp_path):
    path = write(tmp_path, PERIODIC_SIZED.format(keys="min_sites = 20000\n"
                                                      "max_sites = 60000"))
    spec = config.load(path)
    assert spec.geometry.min_sites == 20_000
    iface = spec.interface()
    # the same cell as the library's own search (an independent call), within bounds
    want = fp.Interface.periodic(20e-6, theta=math.radians(5.0), lam=1.006, tol=1e-3,
                                 min_sites=20_000, max_sites=60_000,
                                 radius=5e-6, height=16e-6)
    assert iface.supercell.w_bottom == want.supercell.w_bottom
    assert iface.supercell.w_top == want.supercell.w_top
    assert 20_000 <= iface.top.n_sites + iface.bottom.n_sites <= 60_000
    # sizes() (the memory estimate's view) sees the same grids without building
    (n_top, g_top), (n_bot, g_bot) = spec.geometry.sizes()
    assert (n_top, n_bot) == (iface.top.n_sites, iface.bottom.n_sites)
    assert (g_top, g_bot) == (tuple(iface.supercell.grid_top),
                              tuple(iface.supercell.grid_bottom))
    # the smallest cell within tol is another (smaller) one: the key is not ignored
    smallest = config.load(write(tmp_path, PERIODIC_SIZED.format(keys=""), "s.toml"))
    assert smallest.interface().top.n_sites < 20_000 / 2


@pytest.mark.parametrize("keys, match", [
    ("min_sites = 1", "min_sites"),
    ("min_sites = 2.5", "min_sites"),
    ("min_sites = 5000\nmax_sites = 4000", "min_sites"),
    ("min_sites = 5000\nsupercell = [[39, 62], [44, 58]]", "min_sites"),
])
def test_min_sites_is_validated(tmp_path, keys, match):
    path = write(tmp_path, PERIODIC_SIZED.format(keys=keys))
    with pytest.raises(ValueError, match=match) as info:
        config.load(path)
    assert str(path) in str(info.value)


def test_min_sites_is_periodic_only(tmp_path):
    path = write(tmp_path, TINY.replace("[material]", "min_sites = 100\n[material]", 1))
    with pytest.raises(ValueError, match="min_sites"):
        config.load(path)


def test_cache_dir_env(monkeypatch, tmp_path):
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "c"))
    assert config.cache_dir() == tmp_path / "c"
    assert config.kernel_cache_dir() == tmp_path / "c" / "kernels"
    monkeypatch.setenv(config.CACHE_ENV, "off")
    assert config.cache_dir() is None and config.kernel_cache_dir() is None
    monkeypatch.delenv(config.CACHE_ENV)
    assert config.cache_dir().name == "fftpillar"


def test_fft_mode_gets_the_kernel_cache_and_wisdom_by_default(tmp_path, monkeypatch):
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path))
    spec = config.load(config.example_path("paper-theta5"))
    assert spec.substrate_options()["cache_dir"] == str(tmp_path / "kernels")
    assert spec.substrate_options()["wisdom_file"] == str(tmp_path / "wisdom.json")
    # a run file may not name files fftpillar writes (issue 15 item 2): refused
    for key in ("cache_dir", "wisdom_file"):
        text = TINY + f'[substrate]\nmode = "fft"\noptions = {{threads = 1, {key} = "x"}}\n'
        with pytest.raises(ValueError, match=f"options: {key}: a run file may not"):
            config.loads(text)
    monkeypatch.setenv(config.CACHE_ENV, "off")            # caching off: neither
    assert config.loads(TINY + '[substrate]\nmode = "fft"\n').substrate_options() == {}
    with pytest.raises(ValueError, match="options"):
        config.loads(TINY + '[substrate]\nmode = "dense"\noptions = {threads = 1}\n')


# ----------------------------------------------------------------- pair laws
def test_laws_is_the_one_registry():
    from fftpillar import contact
    assert config.LAWS is contact.LAWS
    assert config.LAWS == {"bending": fp.BendingLaw, "beam": fp.BeamLaw,
                           "quartic": fp.QuarticLaw, "rod": fp.RodLaw,
                           "table": fp.TableLaw}


def test_bending_law_keys_map_onto_the_class(tmp_path):
    text = TINY.replace('law = "beam"', 'law = "bending"\nrelease = "both"\n'
                        'friction_mu = 0.6\nmu = 0.3\n'
                        'gap_rule = "cantilever"\nlever_arm = 1.1e-5')
    spec = config.load(write(tmp_path, text))
    assert spec.law == fp.BendingLaw(h_c=8e-6, release="both",
                                     friction_mu=0.6, mu=0.3, gap_rule="cantilever",
                                     lever_arm=1.1e-5)
    # A rule without equilibria is refused in a run file too, in one line.
    refused = TINY.replace('law = "beam"', 'law = "bending"\ntransverse = "contact"')
    with pytest.raises(ValueError, match=r"\[contact\] transverse: got 'contact'") as info:
        config.load(write(tmp_path, refused))
    assert "\n" not in str(info.value)
    assert spec.law.summary()["release"] == "both"
    bad = TINY.replace('law = "beam"', 'law = "bending"\nrelease = "late"')
    with pytest.raises(ValueError, match=r"\[contact\] release: got 'late'") as info:
        config.load(write(tmp_path, bad))
    assert "\n" not in str(info.value)
    unknown = TINY.replace('law = "beam"', 'law = "bending"\neps = 0.1')  # a beam key
    with pytest.raises(ValueError, match=r"\[contact\] eps: unknown key"):
        config.load(write(tmp_path, unknown))


def test_beam_law_coulomb_keys(tmp_path):
    text = TINY.replace('law = "beam"', 'law = "beam"\nfriction_mu = 0.5\neps = 0.1')
    spec = config.load(write(tmp_path, text))
    assert spec.law == fp.BeamLaw(h_c=8e-6, friction_mu=0.5, eps=0.1)


def test_every_example_uses_the_rod_law():
    # The built-in examples use the default law, the rod law (none states another),
    # with its own defaults; h_c and mu as before the default changed, and the rod's
    # bases tilt on the example's own substrate ([material] thickness).
    for name in config.example_names():
        spec = config.load(config.example_path(name))
        assert isinstance(spec.law, fp.RodLaw), name
        # (a RodLaw compares by identity, its memo holds tables: compare the
        # parameters, which its summary lists, the cache folder apart)
        assert spec.law.summary() == fp.RodLaw(
            h_c=spec.law.h_c, mu=0.4, thickness=spec.material.thickness).summary(), name
        assert spec.law.h_c == (2.4e-3 if name == "mm-5x5" else 8e-6), name


def test_prepare_runs_the_supercell_search_once(monkeypatch):
    # issue 22: sizes() ran the supercell search three times per prepare (memory
    # estimate before and after the build); it is kept by the geometry table now
    from fftpillar import runner
    calls = []
    real = config.find_supercell

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(config, "find_supercell", counting)
    spec = config.load(config.example_path("periodic"))
    runner.prepare(spec)
    assert len(calls) == 1
    assert spec.sizes() == spec.geometry.sizes() and len(calls) == 1


def test_pillar_material_table_sets_the_pillars_apart_from_the_substrates(tmp_path):
    """issue 23: rigid substrates from a run file ([pillar_material]), as the Python
    API's ``pillar_material`` does: the same curve, and the summary records it."""
    import fftpillar as fp
    from fftpillar import cli
    from cases import TINY
    rigid = TINY.replace("[material]\nshear_modulus = 0.67e6\n",
                         "[material]\nshear_modulus = 1e12\n") + \
        "[pillar_material]\nshear_modulus = 0.67e6\npoisson = 0.5\n"
    spec = config.loads(rigid)
    assert spec.pillar_material == fp.Material(0.67e6, 0.5)
    assert spec.pillars().shear_modulus == 0.67e6          # not the substrate's 1e12
    model = spec.model()
    assert model.pillars.shear_modulus == 0.67e6 and model.material.shear_modulus == 1e12
    case = tmp_path / "rigid.toml"
    case.write_text(rigid)
    assert cli.main(["run", str(case), "-o", str(tmp_path / "out"), "-q"]) == 0
    got = fp.load_run(tmp_path / "out")
    assert got.summary["pillar_material"]["shear_modulus"] == 0.67e6
    iface = spec.interface()
    ref = fp.slide(iface, spec.law, spec.material, spec.drive, relaxation=spec.relaxation,
                   pillar_material=fp.Material(0.67e6, 0.5), mode=spec.substrate.mode)
    np.testing.assert_array_equal(got.shear_stress, ref.shear_stress)
    # without the table the pillars are the substrate's (1e12 Pa): a different curve
    stiff = config.loads(rigid.split("[pillar_material]")[0])
    assert stiff.pillar_material is None and stiff.pillars().shear_modulus == 1e12
    with pytest.raises(ValueError, match=r"\[pillar_material\] poisson: got 0.7"):
        config.loads(rigid.replace("[pillar_material]\nshear_modulus = 0.67e6\npoisson = 0.5",
                                   "[pillar_material]\nshear_modulus = 0.67e6\npoisson = 0.7"))
