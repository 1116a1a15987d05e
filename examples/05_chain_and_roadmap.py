"""Chains and roadmaps: sets composed backward along a sequence of paths (the paper's
future work), and the routes of a small roadmap to a goal, fastest first.

    python examples/05_chain_and_roadmap.py

A planar 2R arm through four configurations: A -> B is smooth into B -> C (parallel
tangents), C is a corner where the arm must stop. Prints only.
"""

import kinoreach as kr


def main() -> None:
    robot = kr.robots.planar2r(lengths=(1.0, 0.8), torque_limits=(30.0, 12.0))
    qa, qb, qc, qd = [0.3, 0.2], [0.74, -0.24], [1.4, -0.9], [0.6, -1.5]   # qb on qa -> qc
    segments = [kr.Problem(robot, kr.JointLine(a, b)) for a, b in ((qa, qb), (qb, qc), (qc, qd))]
    cs = kr.chain(segments, kr.Target(1.0, 0.0, 0.0), eps=0.01)   # to rest at qd
    print("junctions:", cs.kinds, "windows:", [tuple(round(w, 3) for w in win) for win in cs.windows])
    fast = cs.fastest([0.0, 0.0])            # per-segment fastest, speeds mapped at junctions
    print("fastest from rest:", [round(float(d), 3) for d in fast.durations],
          f"= {fast.duration:.3f} s")
    run = kr.simulate_chain(cs, [0.1, 3.0])  # Theorem 1's closed loop across the junctions
    print("closed loop from (0.1, 3):", run.status,
          "junction speeds", [round(float(v), 4) for v in run.junction_speeds])

    nodes = {"A": qa, "B": qb, "C": qc, "D": qd}
    edges = [(a, b, kr.JointLine(nodes[a], nodes[b]))
             for a, b in (("A", "B"), ("B", "C"), ("C", "D"), ("B", "D"), ("A", "D"))]
    plan = kr.Roadmap(nodes, edges).plan(robot, goal="D", target=kr.Target(1.0, 0.0, 0.0))
    report = plan.routes("A", x0=[0.0, 0.0])
    for route in report.routes:              # fastest first
        print("-".join(route.nodes), route.chainset.kinds, f"{route.duration:.3f} s")
    print("excluded:", report.excluded)


if __name__ == "__main__":
    main()
