"""Command line: invalid scenarios exit 2 with a message naming the field; flux table."""

import pytest

from saltation.cli import main


@pytest.mark.parametrize("body, field", [
    ("[wind]\nustar = 'fast'\n", "wind.ustar"),
    ("[wind]\nustar = -0.3\n", "wind.ustar"),
    ("[bed]\ndelta0_dm = -1.0\n", "bed.delta0_dm"),
    ("[run]\ndt = 1e-5\n", "run.dt"),
    ("[wind]\nspeed = 3.0\n", "wind.speed"),
])
def test_invalid_scenario_exits_2_naming_the_field(tmp_path, capsys, body, field):
    f = tmp_path / "bad.toml"
    f.write_text(body)
    out = tmp_path / "out.nc"
    assert main(["run", str(f), "-q", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err
    assert not out.exists() and not list(tmp_path.glob("*.part"))


def test_flux_table(capsys):
    assert main(["flux", "--ustar", "0.2:0.4:0.1", "--cover", "0,15"]) == 0
    lines = [l for l in capsys.readouterr().out.splitlines() if not l.startswith(("#", "u*"))]
    assert len(lines) == 3
    assert main(["flux", "--ustar", "-1", "--cover", "1"]) == 2
