"""Software-in-the-loop Crazyflie 2.x that speaks MAVLink 2 (docs/firmware_sim.md).

Modules, in the order the data flows:
- params: every number with its unit and source (frozen dataclasses);
- commander: setpoint rules, thrust lock, watchdog and tumble check (supervisor);
- pid: the firmware's attitude + rate PID cascade as a pure step function in firmware units;
- mixer: legacy quad-X power distribution with the cap; motors: Förster curve + first-order lag;
- rigid_body: 6-DOF body with quaternion attitude and the floor; filters: the gyro's 2-pole low-pass;
- loco: TWR ranging with noise, outliers and the 4-sigma gate; estimator: the error-state EKF;
- vehicle: the 1 kHz loop tying them together (``Vehicle.truth`` vs ``Vehicle.estimate``);
- clock, link, mavlink_endpoint, param_table, truth_log, cli: time, UDP and serial, MAVLink, parameters, CLI;
- crtp_endpoint: CRTP over UDP for cflib (a real Crazyflie's protocol); setpoint_log: latency figures.

Imports protocols/ only, never gcs/.
"""
