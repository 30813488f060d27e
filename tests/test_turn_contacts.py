"""report.json's ``collisions``: every contact the simulated robot made, on a leg or on a turn on the spot."""

from __future__ import annotations

from pathlib import Path

from free_space_world import free_space_world

from hybridmap.config import load_config
from hybridmap.explore import _Session

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _room(tmp_path: Path) -> str:
    return free_space_world(tmp_path, "room", [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [0.0, 0.0]])


def test_a_turn_that_touches_a_wall_is_a_collision_of_the_run(tmp_path):
    """The back-off after a contact turns round on the spot, 5 mm from the wall: the turn's shift
    (alpha4, here 10 cm per rad) touches it about every other time. The run counted the contacts of its
    legs only (measured: a run on a 0.55 m door reported 1 collision where the robot made 2, the second
    the back-off's turn)."""
    contacts = 0
    for seed in range(6):
        over = [f"world.path={_room(tmp_path)}", "world.start=[3.795, 2.0, 0.0]", f"run.seed={seed}"]
        run = _Session(load_config(CONFIGS / "default.toml", [*over, "odometry.alpha4=0.01"]), None)
        assert float(run.world.clearance(run.robot.true_pose[:2])) < 0.21  # facing the wall x = 4
        run.back_off(0.0)  # the turn alone
        assert run.collisions == run.robot.collisions
        contacts += run.collisions
    assert contacts >= 1


def test_the_reverse_back_off_leaves_a_wall_without_touching_it_again(tmp_path):
    """``[run] back_off = "reverse"`` (ROS nav2's back-up): from 5 mm off the wall it touched, the robot
    drives 0.15 m straight back, facing the wall still, and never touches it again; the default's turn
    round on the spot touches it in some of the same six draws (the test above)."""
    contacts = {"turn": 0, "reverse": 0}
    for how in contacts:
        for seed in range(6):
            over = [f"world.path={_room(tmp_path)}", "world.start=[3.795, 2.0, 0.0]", f"run.seed={seed}"]
            over += ["odometry.alpha4=0.01", f"run.back_off={how}"]
            run = _Session(load_config(CONFIGS / "default.toml", over), None)
            before = float(run.world.clearance(run.robot.true_pose[:2]))
            run.back_off(0.15)
            contacts[how] += run.collisions
            if how == "reverse":
                x, _, th = run.robot.true_pose
                assert abs(th) < 0.05 and 3.6 < x < 3.68  # backwards along -x, still facing the wall
                assert float(run.world.clearance(run.robot.true_pose[:2])) > before + 0.12
    assert contacts["reverse"] == 0 < contacts["turn"]
