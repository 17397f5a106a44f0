"""Wire contracts shared by the ground station (gcs) and the emulator (firmware_sim).

Nothing here imports either side. Modules:
- frames: world z-up / body FLU  <->  MAVLink NED / FRD, Euler angles and quaternions.
- thrust: the meaning of the Crazyflie's 16-bit thrust command (Förster 2015 per-motor curve).
- setpoint: SET_ATTITUDE_TARGET fields <-> the firmware's roll/pitch/yaw-rate/thrust16 setpoint.
"""
