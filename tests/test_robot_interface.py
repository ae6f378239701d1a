"""The explore loop needs nothing from a robot but the ``RobotAdapter`` interface: an adapter that
forwards only those methods to the simulator, and has no oracle as a real robot has none, collects
the very samples the simulator does, unlabelled (the annotator labels them later)."""

from __future__ import annotations

import numpy as np
import pytest

from caver_cli.config import load_config
from caver_cli.explore.loop import ExploreOptions, run_exploration
from caver_cli.robots import base
from caver_cli.robots.base import RobotAdapter
from caver_cli.store import SampleStore
from tests.explore_helpers import FAST, small_environment


class InterfaceOnly(RobotAdapter):
    """A stand-in for a hardware adapter: the simulated robot seen through the interface alone."""

    name = "interface-only"

    def __init__(self, config, seed: int) -> None:
        from caver_cli.robots.sim import SimRobot

        super().__init__()
        self._robot = SimRobot(config, seed)

    def _connect(self) -> None:
        self._robot.connect()

    def _disconnect(self) -> None:
        self._robot.disconnect()

    def load_scene(self, environment, index: int) -> None:
        self._robot.load_scene(environment, index)

    @property
    def model(self):
        return self._robot.model

    def capture(self):
        return self._robot.capture()

    def joint_positions(self):
        return self._robot.joint_positions()

    def execute(self, path):
        return self._robot.execute(path)

    def strike(self, duration_s=None):
        return self._robot.strike(duration_s)

    def listen(self, duration_s: float):
        return self._robot.listen(duration_s)

    def home(self) -> None:
        self._robot.home()

    def state(self):
        return self._robot.state()

    def restore(self, state) -> None:
        self._robot.restore(state)


@pytest.fixture
def registered(monkeypatch):
    monkeypatch.setitem(base._REGISTRY, InterfaceOnly.name, InterfaceOnly)
    assert InterfaceOnly.name in base.adapter_types()


def _explore(tmp_path, robot_type: str, annotate: str):
    config = load_config(overrides=[*FAST, f"robot.type={robot_type}", f"exploration.annotate={annotate}"])
    store = tmp_path / f"{robot_type}.h5"
    run_exploration(config, ExploreOptions(scene=str(small_environment(tmp_path)), strategy="curious", seed=0,
                                           store=store, budget=2))
    with SampleStore.open(store) as holder:
        return {name: holder.column(name) for name in ("ok", "object", "part", "material", "point", "audio/clip")}


@pytest.mark.slow
def test_an_adapter_with_only_the_interface_collects_the_simulators_samples(tmp_path, registered):
    sim = _explore(tmp_path, "sim", "oracle")
    other = _explore(tmp_path, InterfaceOnly.name, "none")
    assert sim["ok"].sum() == other["ok"].sum() == 4
    for name in ("ok", "object", "part", "point", "audio/clip"):
        np.testing.assert_array_equal(sim[name], other[name], err_msg=name)
    assert set(sim["material"][sim["ok"]]) - {""} and not any(other["material"])


def test_an_oracle_is_required_only_to_annotate(tmp_path, registered):
    """Asking a robot without an oracle for oracle labels is refused before anything is struck."""
    from caver_cli.errors import CaverError

    with pytest.raises(CaverError, match="has no oracle to label the materials it strikes"):
        _explore(tmp_path, InterfaceOnly.name, "oracle")
    assert not (tmp_path / f"{InterfaceOnly.name}.h5").exists()


@pytest.mark.slow
def test_calibrate_works_for_an_adapter_without_an_oracle(tmp_path, registered):
    """The bead and the table strikes need only the interface; without an oracle there is no true error."""
    from caver_cli.tasks.calibrate import calibrate

    report = calibrate(load_config(overrides=[f"robot.type={InterfaceOnly.name}"]), seed=0,
                       out=tmp_path / "calibration.yaml")
    assert report["camera"]["poses"] >= 8 and report["camera"]["residual_mm"] < 5.0
    assert "true_error_mm" not in report["camera"]
    assert min(report["table_strikes"]["snr_db"]) > report["audio"]["threshold_db"]
