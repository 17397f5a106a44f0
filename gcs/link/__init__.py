"""The ground station's MAVLink link layer (docs/links.md).

- ``gcs.link.url``: link URLs -> ``LinkSpec``
- ``gcs.link.transports``: UDP out / UDP in / TCP / serial byte transports and their registry
- ``gcs.link.sitl``: the default link, firmware_sim as a child process
- ``gcs.link.tlog``: flight.tlog writer and reader
- ``gcs.link.mavlink_link``: ``MavlinkLink``, ``LinkStats``, ``TimesyncEstimator``, ``open_link``

Import the submodules explicitly (pymavlink is imported only with mavlink_link).
"""
