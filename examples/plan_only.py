"""Plan one next-best-view step on a small inline map, with nothing but numpy, shapely, scipy and ``nbv``.

The map: a corridor along y in [0, 2] with two rooms north of it (doors at x in [2, 3] and [10, 11]),
a pillar in the west room; the corridor's east end and part of the east room's north wall are frontiers
(free edges) to unexplored space.  The robot stands at the corridor's west end.

Run: ``python examples/plan_only.py``
"""

from __future__ import annotations

import numpy as np

import nbv

S, F = True, False  # solid / free edge labels

# the outer ring, counter-clockwise; label i is for the edge from vertex i to vertex i + 1
OUTER = [
    ((0.0, 0.0), S),  # corridor south wall
    ((14.0, 0.0), F),  # corridor east end: frontier
    ((14.0, 2.0), S),  # corridor north wall (east part)
    ((11.0, 2.0), S),  # door jamb of the east room
    ((11.0, 2.2), S),  # east room south wall
    ((14.0, 2.2), S),  # east room east wall
    ((14.0, 7.0), S),  # east room north wall (east part)
    ((13.0, 7.0), F),  # east room north wall, not seen yet: frontier
    ((9.0, 7.0), S),  # east room north wall (west part)
    ((6.2, 7.0), S),  # east room west wall
    ((6.2, 2.2), S),  # east room south wall
    ((10.0, 2.2), S),  # door jamb
    ((10.0, 2.0), S),  # corridor north wall (middle)
    ((3.0, 2.0), S),  # door jamb of the west room
    ((3.0, 2.2), S),  # west room south wall (east part)
    ((6.0, 2.2), S),  # west room east wall
    ((6.0, 7.0), S),  # west room north wall
    ((0.0, 7.0), S),  # west room west wall
    ((0.0, 2.2), S),  # west room south wall (west part)
    ((2.0, 2.2), S),  # door jamb
    ((2.0, 2.0), S),  # corridor north wall (west part)
    ((0.0, 2.0), S),  # corridor west end
]
PILLAR = [(3.5, 4.5), (3.5, 5.0), (4.0, 5.0), (4.0, 4.5)]


def main() -> None:
    rings = [np.array([v for v, _ in OUTER]), np.array(PILLAR)]
    labels = [[lab for _, lab in OUTER], [S] * 4]
    snapshot = nbv.MapSnapshot.from_labelled_rings(rings, labels)
    sensor = nbv.SensorModel.from_degrees(r_max=6.0, tau_deg=70.0)
    config = nbv.PlannerConfig(seed=0, min_overlap=2.0, free_edge_threshold=0.5)
    pose = (1.0, 1.0, 0.0)
    robot_radius = 0.25

    print(f"map: {snapshot}")
    for name in nbv.STRATEGIES:
        result = nbv.make_planner(name, config).plan(snapshot, pose, sensor, robot_radius)
        print(f"\n== {name} ==")
        if result.goal is None:
            print(f"stopped: {result.stop_reason}")
            continue
        print(f"goal: ({result.goal[0]:.2f}, {result.goal[1]:.2f})")
        print("path: " + " -> ".join(f"({x:.2f}, {y:.2f})" for x, y in result.path))
        print(f"{'rank':>4} {'x':>6} {'y':>6} {'A m2':>7} {'zeta m':>7} {'L m':>6} {'g':>8}")
        for rank, c in enumerate(result.candidates[:5]):
            print(
                f"{rank:>4} {c.position[0]:>6.2f} {c.position[1]:>6.2f} {c.A:>7.2f} {c.zeta:>7.2f} "
                f"{c.L:>6.2f} {c.g:>8.3f}"
            )
        steps = ", ".join(f"{k} {1e3 * v:.1f}" for k, v in result.timings.items())
        print(f"{len(result.candidates)} feasible candidates; ms: {steps}")

    # an operator's goal, checked like a candidate (Section 7.1)
    for goal in [(12.0, 5.0), (0.1, 1.0)]:
        try:
            check = nbv.validate_goal(snapshot, pose, goal, robot_radius, sensor=sensor)
            print(f"\noperator goal {goal}: accepted, path length {check.L:.2f} m, zeta {check.zeta:.2f} m")
        except nbv.GoalRefused as refusal:
            print(f"\noperator goal {goal}: refused ({refusal})")


if __name__ == "__main__":
    main()
