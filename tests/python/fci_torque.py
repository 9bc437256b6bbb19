"""Torque-controlled libfranka programs, as a user writes them, on the twin's dynamic arm.

    python fci_torque.py HOST pylibfranka|panda_py [physics]

`pylibfranka` (libfranka 0.21, robot server version 10: its active-control loop) or `panda_py`
(panda-python's libfranka 0.9.2, version 5: the callback loop). In turn: libfranka's own model
at the twin's state (version 10 builds it from the URDF the twin serves), a zero-torque loop,
a joint impedance loop holding its pose, a torque step beyond the 1000 N m/s rate, a torque
beyond joint 7's range, each reflex recovered. Prints one JSON object on its last line.

`spring` runs libfranka's joint impedance loop for 1.5 s while the scenario pushes the flange,
and reports how far the arm gave way and where it ended. `consecutive` runs torque, joint
velocity and joint position motions back to back, each ending while the arm still moves and
the next started at once (no sleep, as libfranka's generate_consecutive_motions does), and
reports each motion's error (none expected) and the speed the arm ended it at. `physics` (pylibfranka, on a twin without friction, motor inertia or torque lag) instead
commands M(q) a + c(q, dq) from libfranka's own model and reports the acceleration the arm
shows against a, then coasts after a push and reports the kinetic energy 1/2 dq' M dq.
"""
import json
import math
import sys
import time
from pathlib import Path

HOST, LIB = sys.argv[1:3]
MODE = sys.argv[3] if len(sys.argv) > 3 else "programs"
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples" / "python"))
from twin_names import LIBFRANKA_ERRORS as ERRORS  # noqa: E402

K = [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0]  # libfranka's joint impedance example
D = [50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0]


def names(errors):
    return [n for n in ERRORS if bool(getattr(errors, n, False))]


def state_of(s):
    return {
        "q": list(s.q),
        "dq": list(s.dq),
        "tau_J": list(s.tau_J),
        "tau_J_d": list(s.tau_J_d),
        "tau_ext_hat_filtered": list(s.tau_ext_hat_filtered),
        "O_F_ext_hat_K": list(s.O_F_ext_hat_K),
        "robot_mode": str(s.robot_mode).split(".")[-1].lstrip("k"),
        "current_errors": names(s.current_errors),
        "last_motion_errors": names(s.last_motion_errors),
        "success_rate": s.control_command_success_rate,
    }


def error_of(e):
    return {"type": type(e).__name__, "message": str(e)}


class PyLibfranka:
    def __init__(self, host):
        import pylibfranka as f
        self.f = f
        self.robot = f.Robot(host, f.RealtimeConfig.kIgnore)

    def read(self):
        return self.robot.read_once()

    def torque_loop(self, torque_of, duration):
        """torque_of(t, state) -> 7 torques; returns (first state, last state, cycles)."""
        ctl = self.robot.start_torque_control()
        t, first, n = 0.0, None, 0
        while True:
            s, d = ctl.readOnce()
            if first is None:
                first = s
            else:
                t += d.to_sec()
            cmd = self.f.Torques(torque_of(t, s))
            done = t >= duration
            cmd.motion_finished = done
            ctl.writeOnce(cmd)
            n += 1
            if done:
                return first, s, n

    def _generator_loop(self, ctl, command_of, duration):
        t, first, n, last = 0.0, None, 0, None
        while True:
            s, d = ctl.readOnce()
            if first is None:
                first = s
            else:
                t += d.to_sec()
            cmd = command_of(t, first)
            done = t >= duration
            cmd.motion_finished = done
            ctl.writeOnce(cmd)
            n, last = n + 1, s
            if done:
                return first, last, n

    def velocity_loop(self, dq_of, duration):
        """dq_of(t) -> 7 joint velocities; returns (first state, last state, cycles)."""
        f = self.f
        ctl = self.robot.start_joint_velocity_control(f.ControllerMode.JointImpedance)
        return self._generator_loop(ctl, lambda t, s0: f.JointVelocities(dq_of(t)), duration)

    def position_loop(self, q_of, duration):
        """q_of(t, q0) -> 7 joint positions; returns (first state, last state, cycles)."""
        f = self.f
        ctl = self.robot.start_joint_position_control(f.ControllerMode.JointImpedance)
        return self._generator_loop(
            ctl, lambda t, s0: f.JointPositions(q_of(t, list(s0.q_d))), duration)

    def model(self):
        return self.robot.load_model()

    def recover(self):
        self.robot.automatic_error_recovery()


class PandaPy:
    def __init__(self, host):
        from panda_py import libfranka as l
        self.l = l
        self.robot = l.Robot(host, realtime_config=l.RealtimeConfig.kIgnore)

    def read(self):
        return self.robot.read_once()

    def torque_loop(self, torque_of, duration):
        st = {"t": 0.0, "first": None, "last": None, "n": 0}

        def callback(s, d):
            if st["first"] is None:
                st["first"] = s
            else:
                st["t"] += d.to_sec()
            st["last"] = s
            st["n"] += 1
            cmd = self.l.Torques(torque_of(st["t"], s))
            cmd.motion_finished = st["t"] >= duration
            return cmd

        # libfranka's rate limiter and filter off: the program's own stream is what is checked
        self.robot.control(callback, limit_rate=False, cutoff_frequency=1000.0)
        return st["first"], st["last"], st["n"]

    def _generator_loop(self, control, make, values_of, duration):
        st = {"t": 0.0, "first": None, "last": None, "n": 0}

        def callback(s, d):
            if st["first"] is None:
                st["first"] = s
            else:
                st["t"] += d.to_sec()
            st["last"] = s
            st["n"] += 1
            cmd = make(values_of(st["t"], st["first"]))
            cmd.motion_finished = st["t"] >= duration
            return cmd

        control(callback, limit_rate=False, cutoff_frequency=1000.0)
        return st["first"], st["last"], st["n"]

    def velocity_loop(self, dq_of, duration):
        return self._generator_loop(self.robot.control_joint_velocity, self.l.JointVelocities,
                                    lambda t, s0: dq_of(t), duration)

    def position_loop(self, q_of, duration):
        return self._generator_loop(self.robot.control_joint_position, self.l.JointPositions,
                                    lambda t, s0: q_of(t, list(s0.q_d)), duration)

    def model(self):
        return None

    def recover(self):
        self.robot.automatic_error_recovery()


def fresh(robot):
    time.sleep(0.05)
    robot.read()
    return robot.read()


def mass_times(model, s, a):
    m = model.mass(s)  # column-major 7x7
    return [sum(m[i + 7 * j] * a[j] for j in range(7)) for i in range(7)]


def physics(robot):
    """Computed torque through libfranka's model, and the energy of a free coast."""
    model = robot.model()
    amplitude = [0.5, 0.3, 0.0, -0.8, 0.0, 0.6, 1.0]  # rad/s^2

    def accel(t):
        # zero for the first 50 ms, while the client's first commands may still answer states
        # the twin sent as the motion started (a cycle's command then acts on a later one)
        t = max(t - 0.05, 0.0)
        return [a * math.sin(2.0 * math.pi * t / 0.5) for a in amplitude]
    log = []

    def computed(t, s):
        a = accel(t)
        log.append((list(s.dq), a))
        c = model.coriolis(s)
        return [m + ci for m, ci in zip(mass_times(model, s, a), c)]
    robot.torque_loop(computed, 0.55)
    # a command answers its state; the next state shows the cycle's acceleration
    worst, peak = 0.0, 0.0
    for (dq0, a), (dq1, _) in zip(log, log[1:]):
        for i in range(7):
            worst = max(worst, abs((dq1[i] - dq0[i]) / 0.001 - a[i]))
            peak = max(peak, abs(a[i]))
    out = {"computed": {"cycles": len(log), "max_error": worst, "max_acceleration": peak}}
    time.sleep(0.3)

    # a short push, then zero torque: the robot compensates gravity, nothing else acts
    energies = []

    def coast(t, s):
        if t >= 0.1:
            energies.append(0.5 * sum(d * m for d, m in zip(s.dq, mass_times(model, s, s.dq))))
            return [0.0] * 7
        a = min(t, 0.1 - t)
        return [60.0 * a, 30.0 * a, 0, -60.0 * a, 0, 0, 0]
    robot.torque_loop(coast, 0.4)
    out["coast"] = {"first": energies[0], "last": energies[-1], "min": min(energies),
                    "max": max(energies), "cycles": len(energies)}
    print(json.dumps(out))


def spring(robot):
    """Joint impedance around the start while the world pushes: the deflection over time."""
    q0 = list(robot.read().q)
    log = []

    def impedance(t, s):
        log.append((t, max(abs(s.q[i] - q0[i]) for i in range(7)),
                    max(abs(x) for x in s.tau_ext_hat_filtered)))
        return [K[i] * (q0[i] - s.q[i]) - D[i] * s.dq[i] for i in range(7)]
    robot.torque_loop(impedance, 1.5)
    peak = max(log, key=lambda e: e[1])
    print(json.dumps({"cycles": len(log), "peak_deflection": peak[1], "peak_t": peak[0],
                      "final_deflection": log[-1][1], "tau_ext_peak": max(e[2] for e in log),
                      "tau_ext_final": log[-1][2]}))


def consecutive(robot):
    """Motions back to back, each ending while the arm moves: none may be refused."""
    def push(sign, joint, peak):
        # a torque ramped within the rate limit (20 ms up), held: the joint speeds up
        def tau(t, s):
            out = [0.0] * 7
            out[joint] = sign * peak * min(t / 0.02, 1.0)
            return out
        return tau

    def stop_fast(t, duration, peak):
        # up to `peak` rad/s and down again within the bounds, the last 60 ms a quick cosine stop
        if t >= duration:
            return 0.0
        if t > duration - 0.06:
            return peak * (1 + math.cos(math.pi * (t - duration + 0.06) / 0.06)) / 2
        return peak * min(t / 0.3, 1.0) ** 2 * (3 - 2 * min(t / 0.3, 1.0))

    motions = [
        ("torque", lambda: robot.torque_loop(push(1.0, 0, 1.0), 0.4)),
        ("torque", lambda: robot.torque_loop(push(-1.0, 0, 1.0), 0.4)),
        ("velocity", lambda: robot.velocity_loop(
            lambda t: [0, 0, 0, stop_fast(t, 0.6, 0.4), 0, -stop_fast(t, 0.6, 0.4), 0], 0.6)),
        ("torque", lambda: robot.torque_loop(push(1.0, 3, 0.6), 0.3)),
        ("position", lambda: robot.position_loop(
            lambda t, q0: [q0[0], q0[1], q0[2], q0[3],
                           q0[4] + 0.15 * (1 - math.cos(math.pi * min(t / 0.4, 1.0))) / 2,
                           q0[5], q0[6]], 0.4)),
        ("torque", lambda: robot.torque_loop(push(-1.0, 3, 0.6), 0.3)),
        ("velocity", lambda: robot.velocity_loop(
            lambda t: [0, 0, stop_fast(t, 0.5, 0.3), 0, 0, 0, 0], 0.5)),
    ]
    out = []
    for kind, run in motions:
        try:
            first, last, n = run()
            out.append({"kind": kind, "error": None, "cycles": n,
                        "first_mode": state_of(first)["robot_mode"],
                        "end_speed": max(abs(v) for v in last.dq),
                        "end_mode": state_of(last)["robot_mode"]})
        except Exception as e:
            out.append({"kind": kind, "error": error_of(e)})
            break
    time.sleep(0.3)
    print(json.dumps({"motions": out, "after": state_of(robot.read())}))


def main():
    robot = (PyLibfranka if LIB == "pylibfranka" else PandaPy)(HOST)
    if MODE == "consecutive":
        consecutive(robot)
        return
    if MODE == "spring":
        spring(robot)
        return
    if MODE == "physics":
        physics(robot)
        return
    out = {"lib": LIB}
    s = robot.read()
    out["start"] = state_of(s)
    model = robot.model()

    # zero torque: the robot compensates gravity, the arm stands free
    first, last, n = robot.torque_loop(lambda t, s: [0.0] * 7, 1.0)
    out["zero"] = {"first": state_of(first), "last": state_of(last), "cycles": n}
    out["after_zero"] = state_of(fresh(robot))

    # joint impedance around the start, as libfranka's example writes it
    q0 = list(robot.read().q)

    def impedance(t, s):
        return [K[i] * (q0[i] - s.q[i]) - D[i] * s.dq[i] for i in range(7)]
    first, last, n = robot.torque_loop(impedance, 1.0)
    out["impedance"] = {"q0": q0, "last": state_of(last), "cycles": n}
    time.sleep(0.3)

    # libfranka's own model at a moving state with a load set: a push on joints 1, 4 and 7
    if model is not None:
        robot.robot.set_load(0.8, [0.0, 0.01, 0.05], [0.001, 0, 0, 0, 0.002, 0, 0, 0, 0.003])

        def push(t, s):
            a = min(t, 0.2 - t) if t < 0.2 else 0.0
            return [10.0 * a, 0, 0, -10.0 * a, 0, 0, 2.0 * a]
        _, last, _ = robot.torque_loop(push, 0.15)
        out["model"] = {"q": list(last.q), "dq": list(last.dq), "O_ddP_O": list(last.O_ddP_O),
                        "m_total": last.m_total,
                        "F_x_Ctotal": list(last.F_x_Ctotal), "I_total": list(last.I_total),
                        "mass": list(model.mass(last)), "coriolis": list(model.coriolis(last)),
                        "gravity": list(model.gravity(last))}
        # the load is not on the arm: the robot's compensation of it lifted the wrist
        robot.robot.set_load(0.0, [0.0, 0.0, 0.0], [0.0] * 9)
        time.sleep(0.5)

    # a step of 5 N m on joint 1 from one cycle to the next: 5000 N m/s
    try:
        robot.torque_loop(lambda t, s: [5.0 if t > 0.05 else 0.0, 0, 0, 0, 0, 0, 0], 0.3)
        out["step"] = None
    except Exception as e:
        out["step"] = error_of(e)
    out["after_step"] = state_of(robot.read())
    time.sleep(0.5)
    robot.recover()
    out["recovered_step"] = state_of(fresh(robot))

    # joint 6 ramped at 990 N m/s past its 12 N m (its inertia lets it reach the range before
    # its velocity bound; joint 7's would not), after 50 ms at zero: the motion's first
    # commands may answer states the twin had already sent while the client started
    def ramp(t, s):
        return [0, 0, 0, 0, 0, min(990.0 * max(t - 0.05, 0.0), 20.0), 0]
    try:
        robot.torque_loop(ramp, 0.2)
        out["beyond"] = None
    except Exception as e:
        out["beyond"] = error_of(e)
    out["after_beyond"] = state_of(robot.read())
    time.sleep(1.0)
    robot.recover()
    out["recovered_beyond"] = state_of(fresh(robot))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
