"""Ground-station processes for parts of one fleet, coordinated over Zenoh (docs/fleet-coordination.md).

`gcs fly FLEET.yaml --vehicles cf1,cf2 --coordinate tcp/127.0.0.1:7447` flies only those vehicles; the
other vehicles are flown by other `gcs fly` processes (on this machine or others) that reach the same
Zenoh router (`gcs router`, or a zenohd). What couples the parts:

- a shared plan: every part plans the whole fleet and publishes a digest of the joint plan; nothing flies
  until every part has seen every other with the same digest and the parts cover the fleet exactly once
  (gcs/coordination/digest.py, agreement.py);
- a shared clock: in lockstep each part's FleetClock also waits for the other parts' published clock
  floors, and the shared start spans parts (gcs/coordination/remote_clock.py); for real time, a start
  instant on the wall clock (gcs/coordination/wall_start.py);
- a common abort: a vehicle's fault is published and every part applies the fleet's policy; a part that
  vanishes (its liveliness token is gone) counts as a fault of its vehicles; `gcs abort` lands every part.

The messages are ground-station internal (gcs/coordination/wire.py), not a vehicle contract, so they live
in gcs/, not protocols/.
"""
