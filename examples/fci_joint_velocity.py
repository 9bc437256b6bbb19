"""A libfranka program (pylibfranka, libfranka 0.21): a smooth joint velocity motion of joints
4 and 5, as libfranka's own `generate_joint_velocity_motion` example does. Run it against the
twin: `twin sim --fci 127.0.0.2` and `python examples/fci_joint_velocity.py 127.0.0.2`, or as
`twin check --out /tmp/check -- python examples/fci_joint_velocity.py {host}`. A second
argument sets the half period (s, default 4: an 8 s motion)."""
import math
import os
import sys

import pylibfranka as franka

host = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("FRANKA_HOST", "172.16.0.2")
robot = franka.Robot(host, franka.RealtimeConfig.kIgnore)
control = robot.start_joint_velocity_control(franka.ControllerMode.JointImpedance)
time_max = float(sys.argv[2]) if len(sys.argv) > 2 else 4.0
omega_max, t = 0.5, 0.0
while True:
    state, period = control.readOnce()
    t += period.to_sec()
    cycle = math.floor(math.pow(-1.0, (t - math.fmod(t, time_max)) / time_max))
    omega = cycle * omega_max / 2.0 * (1.0 - math.cos(2.0 * math.pi / time_max * t))
    velocities = franka.JointVelocities([0.0, 0.0, 0.0, omega, omega, omega, omega])
    velocities.motion_finished = t >= 2 * time_max
    control.writeOnce(velocities)
    if velocities.motion_finished:
        break
print("finished at", [round(q, 4) for q in robot.read_once().q])
