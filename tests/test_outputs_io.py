"""Output files: field VTU (meshio round trip, wall distance, metadata) and trajectory files
(VTP poly lines, meshio-readable VTU line segments, npz / csv tables)."""

import json
import os

import meshio
import numpy as np
import pytest

from flowfem import vtkxml
from flowfem.errors import ParameterError
from flowfem.fieldio import json_copy
from flowfem.geometry import UM, straight_channel
from flowfem.mesh import MeshSizes, build_mesh
from flowfem.provenance import git_hash, package_version
from flowfem.stokes import solve_stokes
from tracker import Cells, CellShape, Physics, simulate
from tracker import trajectory_io as tio
from tracker.flows import SimpleShear
from tracker.result import STATUS_NAMES

L, W, H = 60 * UM, 20 * UM, 10 * UM
META = {"case": "channel", "case_hash": "0123abcd", "seed": 7}


@pytest.fixture(scope="module")
def channel():
    layout = straight_channel(L, W, H)
    device = build_mesh(layout, MeshSizes(h_max=4 * UM))
    return solve_stokes(device, flow_rate=0.01e-9 / 60).field()


@pytest.fixture(scope="module", params=["shear", "channel"])
def result(request, channel):
    """A simple-shear run (every cell 'done') or a channel run in which one cell exits
    through the outlet before the end (NaN samples after it left)."""
    if request.param == "shear":
        x0 = np.array([[0, 0, 0], [1, 2, 0], [0, -3, 1]]) * UM
        p0 = np.array([[1, 0, 0], [0.3, 0.5, 0.8], [0, 1, 0]])
        cells = Cells(x0, p0, CellShape(beta=4.0))
        return simulate(SimpleShear(100.0), cells, 0.2, save_every=0.01, physics=Physics.none())
    x0 = np.array([[50, 10, 5], [5, 10, 5]]) * UM
    cells = Cells(x0, np.array([[1, 0, 0], [1, 0.5, 0]]), CellShape())
    res = simulate(channel, cells, 0.02, save_every=1e-3, physics=Physics.none(), rtol=1e-6)
    assert res.status_names == ["exited", "done"] and res.exit_port == ["outlet", None]
    return res


def finite(res):
    return np.isfinite(res.position).all(axis=2)


def test_field_vtu_round_trips_through_meshio(channel, tmp_path):
    path = tmp_path / "field.vtu"
    channel.to_vtu(path, metadata=META)
    assert os.listdir(tmp_path) == ["field.vtu"]  # no temporary file left
    m = meshio.read(path)
    assert [c.type for c in m.cells] == ["tetra10"]
    assert len(m.cells[0].data) == channel.n_elements and len(m.points) == channel.n_nodes
    u = channel.arrays()["node_velocity"]
    np.testing.assert_array_equal(m.point_data["velocity"], u)
    np.testing.assert_array_equal(m.point_data["speed"], np.sqrt((u**2).sum(axis=1)))
    np.testing.assert_allclose(
        m.point_data["pressure"], channel.pressure(m.points), rtol=1e-12, atol=1e-12
    )
    d = m.point_data["wall_distance"]
    np.testing.assert_array_equal(d, channel.wall_distance(m.points)[0])
    # a box duct: the distance to the side walls, floor and ceiling (ports are not walls)
    x, y, z = m.points.T
    box = np.minimum.reduce([y, W - y, z, H - z])
    np.testing.assert_allclose(d, box, rtol=0, atol=1e-9 * L)
    assert d.max() > 0.4 * H and (d == 0).any()
    for meta in (vtkxml.metadata_from_field_data(m.field_data), vtkxml.read_metadata(path)):
        assert {k: meta[k] for k in META} == META
        assert meta["provenance"]["version"] == package_version()
        assert meta["provenance"]["git_commit"] == git_hash()
        assert meta["field"] == channel.metadata and meta["units"]["wall_distance"] == "m"
    channel.to_vtu(tmp_path / "plain.vtu", wall_distance=False)
    plain = meshio.read(tmp_path / "plain.vtu")
    assert set(plain.point_data) == {"velocity", "speed", "pressure"}
    assert vtkxml.read_metadata(tmp_path / "plain.vtu")["provenance"]["version"]


def test_vtp_keeps_every_finite_sample(result, tmp_path):
    path = tmp_path / "traj.vtp"
    tio.write_vtp(result, path, metadata=META)
    assert os.listdir(tmp_path) == ["traj.vtp"]
    back = tio.read_vtp(path)
    ok = finite(result)
    assert len(back["lines"]) == result.n_cells and len(back["points"]) == ok.sum()
    pd, cd = back["point_data"], back["cell_data"]
    for c, line in enumerate(back["lines"]):
        keep = ok[c]
        np.testing.assert_array_equal(back["points"][line], result.position[c, keep])
        np.testing.assert_array_equal(pd["time"][line], result.t[keep])
        np.testing.assert_array_equal(pd["orientation"][line], result.orientation[c, keep])
        np.testing.assert_array_equal(pd["quaternion"][line], result.quaternion[c, keep])
        np.testing.assert_array_equal(pd["velocity"][line], result.velocity[c, keep])
        np.testing.assert_array_equal(pd["contact"][line], result.contact[c, keep])
        assert np.all(pd["cell"][line] == c)
    assert not np.isnan(back["points"]).any()
    np.testing.assert_array_equal(cd["status"], result.status)
    np.testing.assert_array_equal(cd["t_final"], result.t_final)
    meta = back["metadata"]
    names = [meta["status_names"][str(s)] for s in cd["status"]]
    assert names == result.status_names
    ports = [meta["exit_ports"][i] if i >= 0 else None for i in cd["exit_port"]]
    assert ports == (result.exit_port or [None] * result.n_cells)
    assert {k: meta[k] for k in META} == META and meta["format"] == tio.VTP_FORMAT
    assert meta["settings"] == json_copy(result.settings)
    assert meta["provenance"]["git_commit"] == git_hash()
    assert meta["saves"]["n"] == len(result.t)


def test_trajectory_vtu_round_trips_through_meshio(result, tmp_path):
    path = tmp_path / "traj.vtu"
    tio.write_vtu(result, path, metadata=META)
    m = meshio.read(path)
    ok = finite(result)
    cells, saves = np.nonzero(ok)
    np.testing.assert_array_equal(m.points, result.position[cells, saves])
    np.testing.assert_array_equal(m.point_data["time"], result.t[saves])
    np.testing.assert_array_equal(m.point_data["orientation"], result.orientation[cells, saves])
    assert [c.type for c in m.cells] == ["line"]
    seg = m.cells[0].data
    assert len(seg) == (ok.sum(axis=1) - 1).sum()
    owner = m.cell_data["cell"][0]
    assert np.all(cells[seg[:, 0]] == owner) and np.all(cells[seg[:, 1]] == owner)
    assert np.all(saves[seg[:, 1]] == saves[seg[:, 0]] + 1)
    np.testing.assert_array_equal(m.cell_data["status"][0], result.status[owner])
    meta = vtkxml.metadata_from_field_data(m.field_data)
    assert meta["seed"] == 7 and meta["format"] == tio.VTU_FORMAT


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_table_round_trip_is_exact(result, tmp_path, suffix):
    path = tmp_path / ("table" + suffix)
    tio.write_trajectories(result, path, metadata=META)
    assert os.listdir(tmp_path) == [path.name]
    want = tio.table_columns(result)
    got = tio.read_table(path)
    assert list(got.columns) == list(tio.TABLE_COLUMNS) and len(got) == finite(result).sum()
    for k, v in want.items():
        assert got[k].dtype == v.dtype
        np.testing.assert_array_equal(got[k], v, err_msg=k)
    ok = finite(result)
    np.testing.assert_array_equal(got["x"], result.position[..., 0][ok])
    np.testing.assert_array_equal(got["status"], np.repeat(result.status, ok.sum(axis=1)))
    assert {k: got.metadata[k] for k in META} == META
    assert got.metadata["status_names"] == {str(k): v for k, v in STATUS_NAMES.items()}


def test_bad_arguments_name_the_parameter(result, tmp_path):
    def name_of(call):
        with pytest.raises(ParameterError) as info:
            call()
        return info.value.name

    assert name_of(lambda: tio.write_vtp(result, tmp_path / "a.vtu")) == "path"
    assert name_of(lambda: tio.write_table(result, tmp_path / "a.parquet")) == "path"
    assert name_of(lambda: tio.write_vtp(result, tmp_path / "no" / "a.vtp")) == "path"
    (tmp_path / "d.vtp").mkdir()
    assert name_of(lambda: tio.write_vtp(result, tmp_path / "d.vtp")) == "path"
    assert name_of(lambda: tio.write_trajectories(result, tmp_path / "a.txt")) == "path"
    assert name_of(lambda: tio.write_vtp("result", tmp_path / "a.vtp")) == "result"
    empty = type(result)(**{**vars(result), "position": np.zeros((0, 1, 3))})
    assert name_of(lambda: tio.write_table(empty, tmp_path / "a.npz")) == "result"
    gone = type(result)(**{**vars(result), "position": np.full_like(result.position, np.nan)})
    assert name_of(lambda: tio.write_vtp(gone, tmp_path / "a.vtp")) == "result"
    assert name_of(lambda: tio.write_vtp(result, tmp_path / "a.vtp", metadata={1j})) == "metadata"
    assert name_of(lambda: tio.read_table(tmp_path / "missing.npz")) == "path"
    assert name_of(lambda: tio.read_vtp(tmp_path / "missing.vtp")) == "path"
    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    assert name_of(lambda: tio.read_table(tmp_path / "other.csv")) == "path"
    assert sorted(os.listdir(tmp_path)) == ["d.vtp", "other.csv"]  # nothing half-written


def test_metadata_survives_awkward_strings(tmp_path):
    """'--' would end the XML comment; the comment and the field data stay valid."""
    res = simulate(
        SimpleShear(50.0),
        Cells.single((0, 0, 0), (1, 0, 0), CellShape()),
        0.02,
        save_every=0.01,
        physics=Physics.none(),
    )
    meta = {"note": "a -- b --> <c> & 'd' \u00b5m", "seed": None}
    tio.write_vtp(res, tmp_path / "t.vtp", metadata=meta)
    head = (tmp_path / "t.vtp").read_text().splitlines()[1]
    assert head.startswith("<!-- metadata: ") and "--" not in head[4:-3]
    assert json.loads(head[len("<!-- metadata: ") : -len(" -->")])["note"] == meta["note"]
    assert vtkxml.read_metadata(tmp_path / "t.vtp")["note"] == meta["note"]


def test_git_hash_is_dirty_for_code_not_for_stored_chart_data(tmp_path):
    """A chart script that runs after another in one tree (make charts) records a clean
    commit: docs/charts/ holds outputs; any other tracked change is -dirty."""
    import subprocess

    def git(*a):
        subprocess.run(["git", *a], cwd=tmp_path, check=True, capture_output=True)

    (tmp_path / "docs" / "charts").mkdir(parents=True)
    (tmp_path / "docs" / "charts" / "a.json").write_text("{}")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("init", "-q")
    git("add", ".")
    git("-c", "user.email=t@t", "-c", "user.name=t", "commit", "-q", "-m", "c")
    from flowfem.provenance import tree_hash

    clean = tree_hash(tmp_path)
    assert len(clean) == 40
    (tmp_path / "docs" / "charts" / "a.json").write_text('{"new": 1}')
    assert tree_hash(tmp_path) == clean
    (tmp_path / "code.py").write_text("x = 2\n")
    assert tree_hash(tmp_path) == clean + "-dirty"
