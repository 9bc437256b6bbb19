"""A libfranka program, as a user writes one, driving the twin over FCI.

    python fci_client.py HOST pylibfranka|panda_py all|stall

`pylibfranka` (libfranka 0.21, robot server version 10) and `panda_py` (panda-python, which
bundles libfranka 0.9.2: version 5) are the official builds from PyPI. `all` reads the state,
runs a joint velocity and a joint position motion (each command integrated as the robot should),
commands a velocity step (libfranka's ControlException names the reflex), recovers, reads the
client-side model's Jacobian (version 10) and runs one more motion. `stall`
(a twin in real time) stops answering for 60 ms in the middle of a motion. Prints one JSON
object on its last line.
"""
import json
import math
import sys
import time
from pathlib import Path

HOST, LIB, CASE = sys.argv[1:4]
T = 0.001
# libfranka's error names in bit order, from the twin's vocabulary (examples/python/twin_names.py)
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples" / "python"))
from twin_names import LIBFRANKA_ERRORS as ERRORS  # noqa: E402


def names(errors):
    return [n for n in ERRORS if bool(getattr(errors, n, False))]


class PyLibfranka:
    """libfranka 0.21 through its official bindings: the active-control loop."""

    def __init__(self, host):
        import pylibfranka as f
        self.f = f
        self.robot = f.Robot(host, f.RealtimeConfig.kIgnore)

    def read(self):
        s = self.robot.read_once()
        return s

    def _loop(self, ctl, command_of, duration):
        t, first, sent = 0.0, True, []
        while True:
            s, d = ctl.readOnce()
            self.last = s
            if first:
                start, first = list(s.q), False
            else:
                t += d.to_sec()
            values, cmd = command_of(t, start)
            finished = t >= duration
            cmd.motion_finished = finished
            ctl.writeOnce(cmd)
            sent.append(values)
            if finished:
                self.last_q = list(s.q)
                return start, sent

    def velocity(self, profile, duration):
        f = self.f
        ctl = self.robot.start_joint_velocity_control(f.ControllerMode.JointImpedance)
        def command(t, q0):
            v = profile(t)  # once a cycle: a profile may count its calls
            return v, f.JointVelocities(v)
        return self._loop(ctl, command, duration)

    def position(self, path, duration):
        f = self.f
        ctl = self.robot.start_joint_position_control(f.ControllerMode.JointImpedance)
        return self._loop(ctl, lambda t, q0: (path(t, q0), f.JointPositions(path(t, q0))), duration)

    def cartesian_velocity(self, twist_of, duration):
        f = self.f
        ctl = self.robot.start_cartesian_velocity_control(f.ControllerMode.CartesianImpedance)
        return self._loop(ctl, lambda t, q0: (twist_of(t), f.CartesianVelocities(twist_of(t))), duration)

    def cartesian_pose(self, pose_of, duration):
        f = self.f
        ctl = self.robot.start_cartesian_pose_control(f.ControllerMode.CartesianImpedance)
        state = {"start": None}

        def command(t, q0):
            if state["start"] is None:
                state["start"] = list(self.last.O_T_EE_c)
            pose = pose_of(t, state["start"])
            return pose, f.CartesianPose(pose)
        return self._loop(ctl, command, duration)

    def guided(self, duration, mass=10.0, damping=60.0, tau=0.05):
        """An admittance program: the EE moves as a mass-damper pushed by the external force."""
        f = self.f
        ctl = self.robot.start_cartesian_velocity_control(f.ControllerMode.CartesianImpedance)
        t, first, v, force, forces = 0.0, True, [0.0] * 3, [0.0] * 3, []
        while True:
            s, d = ctl.readOnce()
            if first:
                start, first = list(s.O_T_EE), False
            else:
                t += d.to_sec()
            a = T / (tau + T)
            # after `duration` the program lets go of the force and brakes to rest
            pushed = [s.O_F_ext_hat_K[i] if t < duration else 0.0 for i in range(3)]
            force = [force[i] + a * (pushed[i] - force[i]) for i in range(3)]
            forces.append(list(s.O_F_ext_hat_K[:3]))
            d_now = damping if t < duration else 4 * damping
            v = [v[i] + T * (force[i] - d_now * v[i]) / mass for i in range(3)]
            finished = t >= duration and max(abs(x) for x in v) < 1e-4
            cmd = f.CartesianVelocities([*v, 0.0, 0.0, 0.0])
            cmd.motion_finished = finished
            ctl.writeOnce(cmd)
            if finished:
                return start, forces

    def recover(self):
        self.robot.automatic_error_recovery()

    def jacobian(self):
        model = self.robot.load_model()
        s = self.robot.read_once()
        return list(s.q), list(model.zero_jacobian(s)), list(s.O_T_EE)


class PandaPy:
    """libfranka 0.9.2 through panda-python's bindings: the callback loop."""

    def __init__(self, host):
        from panda_py import libfranka as l
        self.l = l
        self.robot = l.Robot(host, realtime_config=l.RealtimeConfig.kIgnore)

    def read(self):
        return self.robot.read_once()

    def _run(self, control, make, values_of, duration):
        state = {"t": 0.0, "first": True, "start": None, "sent": []}

        def callback(s, d):
            if state["first"]:
                state["start"], state["first"] = list(s.q), False
            else:
                state["t"] += d.to_sec()
            values = values_of(state["t"], state["start"])
            cmd = make(values)
            cmd.motion_finished = state["t"] >= duration
            state["sent"].append(values)
            return cmd

        # the rate limiter and the low-pass filter off (1 kHz cut-off): the program's own
        # stream is what the robot checks
        control(callback, limit_rate=False, cutoff_frequency=1000.0)
        return state["start"], state["sent"]

    def velocity(self, profile, duration):
        l = self.l
        return self._run(self.robot.control_joint_velocity, l.JointVelocities,
                         lambda t, q0: profile(t), duration)

    def position(self, path, duration):
        l = self.l
        return self._run(self.robot.control_joint_position, l.JointPositions, path, duration)

    def recover(self):
        self.robot.automatic_error_recovery()

    def jacobian(self):
        return None


def state_of(s):
    return {
        "q": list(s.q),
        "robot_mode": str(s.robot_mode).split(".")[-1].lstrip("k"),
        "current_errors": names(s.current_errors),
        "last_motion_errors": names(s.last_motion_errors),
        "time_s": s.time.to_sec(),
        "success_rate": s.control_command_success_rate,
        "O_T_EE": list(s.O_T_EE),
    }


def fresh_raw(robot):
    """The state after a command: states queued while it was answered are older."""
    time.sleep(0.05)
    robot.read()
    return robot.read()


def fresh(robot):
    return fresh_raw(robot)


def fresh_state(robot):
    return state_of(fresh_raw(robot))


def integrated(start, sent):
    q = list(start)
    for v in sent:
        q = [q[i] + v[i] * T for i in range(7)]
    return q


def error_of(e):
    return {"type": type(e).__name__, "message": str(e)}


def smooth(t, duration, peak):
    return 0.0 if t >= duration else peak * (1 - math.cos(2 * math.pi * t / duration)) / 2


def main():
    robot = (PyLibfranka if LIB == "pylibfranka" else PandaPy)(HOST)
    out = {"lib": LIB}
    out["state"] = state_of(robot.read())
    if CASE == "cartesian":
        # a Cartesian velocity bump along x (0.05 m), then a pose path up z (0.04 m)
        start_pose = list(robot.read().O_T_EE)
        robot.cartesian_velocity(lambda t: [smooth(t, 1.0, 0.1), 0, 0, 0, 0, 0], 1.0)
        out["velocity"] = {"start": start_pose, "end": state_of(robot.read())}

        def up(t, p0):
            p = list(p0)
            p[14] += 0.04 * (1 - math.cos(math.pi * min(t, 1.0))) / 2
            return p
        _, sent = robot.cartesian_pose(up, 1.0)
        out["pose"] = {"last_command": sent[-1], "end": state_of(fresh(robot))}
        print(json.dumps(out))
        return
    if CASE == "guided":
        start, forces = robot.guided(float(sys.argv[4]) if len(sys.argv) > 4 else 3.0)
        out["guided"] = {"start": start, "forces": forces[::50], "end": state_of(fresh(robot))}
        print(json.dumps(out))
        return
    if CASE == "long":
        start, sent = robot.velocity(lambda t: [0, 0, smooth(t, 3.0, 0.2), 0, 0, 0, 0], 3.0)
        # the motion's last state: the commands before the last one integrated
        out["long"] = {"last_q": robot.last_q, "integrated_to_last": integrated(start, sent[:-1])}
        print(json.dumps(out))
        return
    if CASE == "recover":
        # a new program after one was killed mid-motion: what it finds, then recovery
        out["found"] = state_of(robot.read())
        robot.recover()
        out["recovered"] = fresh_state(robot)
        print(json.dumps(out))
        return
    if CASE == "try_move":
        try:
            robot.velocity(lambda t: [0] * 7, 0.1)
            out["try_move"] = None
        except Exception as e:
            out["try_move"] = error_of(e)
        print(json.dumps(out))
        return
    if CASE == "frames":
        # version 5's setters: the EE and K frames and the load appear in the state
        r = robot.robot
        r.set_ee([1.0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0.0, 0.0, 0.1034, 1])
        r.set_k([1.0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0.0, 0.0, 0.05, 1])
        r.set_load(0.8, [0.0, 0.01, 0.05], [0.001, 0, 0, 0, 0.001, 0, 0, 0, 0.001])
        s = fresh_raw(robot)
        out["frames"] = {"F_T_EE": list(s.F_T_EE), "EE_T_K": list(s.EE_T_K), "m_load": s.m_load,
                         "F_x_Cload": list(s.F_x_Cload), "O_T_EE": list(s.O_T_EE)}
        try:
            r.load_model()
            out["model"] = None
        except Exception as e:
            out["model"] = error_of(e)
        print(json.dumps(out))
        return
    if CASE == "stall":
        # the profile by the program's own command count, not the robot's time: a loaded
        # machine's late cycle then asks for no velocity jump (a discontinuity reflex of its
        # own); the one deliberate stall is the 300th command's 60 ms
        count = [0]

        def stalling(t):
            k = count[0]
            count[0] += 1
            if k == 300:
                time.sleep(0.06)  # the program stops answering for 60 ms
            return [0, 0, 0, 0, smooth(k * T, 1.0, 0.3), 0, 0]
        try:
            robot.velocity(stalling, 1.0)
            out["stall"] = None
        except Exception as e:  # libfranka's ControlException
            out["stall"] = error_of(e)
        out["after_stall"] = state_of(robot.read())
        time.sleep(0.5)  # the arm brakes to a stop before recovery
        robot.recover()
        out["recovered"] = fresh_state(robot)
        print(json.dumps(out))
        return

    # a joint velocity motion: a cosine bump on joints 4 and 5
    start, sent = robot.velocity(lambda t: [0, 0, 0, smooth(t, 1.0, 0.3), -smooth(t, 1.0, 0.2), 0, 0], 1.0)
    out["velocity"] = {"start": start, "integrated": integrated(start, sent),
                       "commands": len(sent), "end": state_of(robot.read())}

    # a joint position motion: joints 1 and 7 along a cosine path
    def path(t, q0):
        s = (1 - math.cos(math.pi * min(t, 1.0))) / 2
        return [q0[0] + 0.2 * s, *q0[1:6], q0[6] - 0.3 * s]
    start, sent = robot.position(path, 1.0)
    out["position"] = {"start": start, "last_command": sent[-1], "commands": len(sent),
                       "end": state_of(robot.read())}

    # a velocity step: 0.5 rad/s on joint 1 from one cycle to the next
    try:
        robot.velocity(lambda t: [0.5 if t > 0.05 else 0.0, 0, 0, 0, 0, 0, 0], 0.5)
        out["step"] = None
    except Exception as e:
        out["step"] = error_of(e)
    out["after_step"] = state_of(robot.read())
    time.sleep(0.3)
    robot.recover()
    out["recovered"] = fresh_state(robot)

    jac = robot.jacobian()
    if jac is not None:
        q, j, o_t_ee = jac
        out["model"] = {"q": q, "zero_jacobian": j, "O_T_EE": o_t_ee}

    # the twin runs on: a short motion after the recovery (torque programs: fci_torque.py)
    start, sent = robot.velocity(lambda t: [0, 0, smooth(t, 0.2, 0.1), 0, 0, 0, 0], 0.2)
    out["after_recovery"] = {"integrated": integrated(start, sent), "end": state_of(robot.read())}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
