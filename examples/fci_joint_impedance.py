"""A torque-controlled libfranka program (pylibfranka, libfranka 0.21): a joint impedance
controller, with the gains of libfranka's own `joint_impedance_control` example, that swings
joint 4 by 0.2 rad and back while holding the others; the robot adds gravity, the program
adds the Coriolis torques from libfranka's model. Run it against the dynamic twin:
`twin sim --fci 127.0.0.2` and `python examples/fci_joint_impedance.py 127.0.0.2`, or as
`twin check --out /tmp/check -- python examples/fci_joint_impedance.py {host}`. A second
argument sets the swing's duration (s, default 4)."""
import math
import os
import sys

import pylibfranka as franka

STIFFNESS = [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0]  # N m/rad
DAMPING = [50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0]  # N m s/rad

host = sys.argv[1] if len(sys.argv) > 1 else os.environ.get("FRANKA_HOST", "172.16.0.2")
duration = float(sys.argv[2]) if len(sys.argv) > 2 else 4.0
robot = franka.Robot(host, franka.RealtimeConfig.kIgnore)
model = robot.load_model()
q0 = list(robot.read_once().q)
control = robot.start_torque_control()
t = 0.0
while True:
    state, period = control.readOnce()
    t += period.to_sec()
    swing = 0.1 * (1.0 - math.cos(2.0 * math.pi * min(t, duration) / duration))
    q_d = q0[:3] + [q0[3] + swing] + q0[4:]
    coriolis = model.coriolis(state)
    tau = [STIFFNESS[i] * (q_d[i] - state.q[i]) - DAMPING[i] * state.dq[i] + coriolis[i]
           for i in range(7)]
    torques = franka.Torques(tau)
    torques.motion_finished = t >= duration
    control.writeOnce(torques)
    if torques.motion_finished:
        break
print("finished at", [round(q, 4) for q in robot.read_once().q])
