"""The biped walking with a push, end to end: `cosim run scenarios/walking_push.yaml` (the
biped plant and its controller, 18 muscles = 36 real FMUs through the real engine), then the
checks a researcher makes first, against the plant's own contact forces and the drive FMU's
own current limit."""

import json

import numpy as np
import pandas as pd
import pytest

from cosim.cli import main
from cosim.engine import FmuComponent
from cosim.scenario.loader import parse, read
from cosim.scenario.system import fmu_paths
from tests.conftest import ROOT

SCENARIO = ROOT / "scenarios" / "walking_push.yaml"


@pytest.mark.slow
def test_biped_walks_eight_steps_and_recovers_from_the_push(tmp_path):
    """Bounds (measured on this machine in brackets): trunk pitch within 0.1 rad (0.051);
    hip within 4 cm of the plan (2.1 cm); no point more than 5 mm below the ground (2.4 mm:
    the heel and toe contact sinks 1.5 mm standing on one foot, more at touchdown); on a
    loaded foot (over 20 % of the weight) the centre of pressure between heel and toe (+1 mm
    for the foot's roll), the friction demand |Fx|/Fz below mu, and the held stance foot
    sliding less than 3 mm over a single support (0.8 mm); the controller's predicted centre
    of pressure within the sole's margins; every drive current within the MotorDrive FMU's
    own I_peak; during the push the stance foot is at its toe limit (the push is one it
    cannot hold) for most of the time (77 %)."""
    out = tmp_path / "walking_push.csv"
    assert main(["run", str(SCENARIO), "-o", str(out), "-q"]) == 0
    df = pd.read_csv(out, comment="#")
    scenario, _ = parse(read(SCENARIO), SCENARIO)
    b, weight = scenario.biped, (scenario.biped.trunk_mass + 2 * (2.0 + 2.0 + scenario.biped.foot_mass)) * 9.81
    assert df.time.iloc[-1] == pytest.approx(4.0) and df["leg.step"].max() == 7  # all eight steps
    assert df["leg.pitch"].abs().max() < 0.1
    assert df["leg.hip_deviation"].max() < 0.04
    assert df["leg.lowest_z"].min() > -5e-3
    margin = scenario.walking_control.cop_margin
    for leg, (s, side) in enumerate((("L", "left"), ("R", "right"))):
        ankle = df[f"leg.{side}_ankle_x"]
        loaded = df[f"leg.fz_{s}"] > 0.2 * weight
        cop = df[f"leg.cop_{s}"][loaded] - ankle[loaded]
        assert cop.min() > -b.heel - 1e-3 and cop.max() < b.toe + 1e-3
        assert df[f"leg.friction_demand_{s}"][loaded].max() < b.contact.friction
        single = (df["leg.stance_leg"] == leg) & (df["leg.double_support"] == 0)
        spells = (single != single.shift()).cumsum()[single]
        assert max(np.ptp(ankle[spells.index[spells == k]]) for k in spells.unique()) < 3e-3
        predicted = df["leg.cop_predicted"][single] - ankle[single]
        assert predicted.min() > -b.heel + margin - 1e-4 and predicted.max() < b.toe - margin + 1e-4
    i_peak = FmuComponent(fmu_paths(scenario).drive, "probe").variables["I_peak"].start
    currents = df[[c for c in df if c.startswith("drive_") and c.endswith(".i")]]
    assert currents.shape[1] == 18 and currents.abs().max().max() <= i_peak * (1 + 1e-6)
    push = df[(df.time >= 1.6) & (df.time < 1.7)]
    assert push["leg.cop_limited"].mean() > 0.5
    health = json.loads(out.with_name(out.name + ".json").read_text())["health"]["checks"]
    for key in ("min_foot_normal_force", "lowest_body_point", "peak_trunk_pitch", "max_friction_demand"):
        assert health[key]["ok"], (key, health[key])  # the run health agrees with the checks above
    assert health["lowest_body_point"]["value"] == pytest.approx(df["leg.lowest_z"].min())
    assert health["peak_trunk_pitch"]["value"] == pytest.approx(df["leg.pitch"].abs().max())


@pytest.mark.slow
def test_swing_feet_placed_in_the_world_recover_a_push_the_planned_hip_cannot(tmp_path):
    """A 40 N push (1.6-1.7 s, README "Push recovery"): with the swing leg's targets from the
    measured hip and pitch (world_footholds, the default) the walk takes its eight steps, the
    trunk within 0.1 rad of upright (measured 0.087) and the hip ends within 20 mm of its plan
    (5.5 mm); the same controller steering the swing leg from the planned hip falls (trunk
    pitch 2.2 rad)."""
    def walk(name, *settings):
        out = tmp_path / f"{name}.csv"
        args = ["run", str(SCENARIO), "-o", str(out), "-q", "--set", "external_forces.0.force=[40, 0]"]
        assert main(args + [a for s in settings for a in ("--set", s)]) == 0
        return pd.read_csv(out, comment="#")

    world, planned = walk("world"), walk("planned", "walking_control.world_footholds=false")
    assert world["leg.pitch"].abs().max() < 0.1 and world["leg.lowest_z"].min() > -5e-3
    assert world["leg.hip_deviation"].iloc[-1] < 0.02 and world["leg.step"].max() == 7
    assert planned["leg.pitch"].abs().max() > 1.0
