import pylibfranka as f
r = f.Robot("127.0.0.4", f.RealtimeConfig.kIgnore)
r.set_collision_behavior([20.0,21,22,23,24,25,26],[30.0,31,32,33,34,35,36],[10.0,11,12,13,14,15],[40.0,41,42,43,44,45])
r.set_joint_impedance([3000.0,3001,3002,3003,3004,3005,3006])
r.set_cartesian_impedance([1000.0,1001,1002,100,101,102])
r.set_load(0.5, [0.01,0.02,0.03], [0.1,0,0, 0,0.2,0, 0,0,0.3])
r.automatic_error_recovery()
try:
    r.start_joint_velocity_control(f.ControllerMode.JointImpedance)
except Exception as e:
    print("move:", e)
