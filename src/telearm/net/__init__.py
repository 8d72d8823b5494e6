"""The two network stations: arm frames operator -> robot over Zenoh (QUIC, mutual TLS), robot state back.

One module per concept: ``messages`` (the v1 wire schema), ``gate`` (which frames the robot accepts),
``keys`` (the stations' CA and certificates), ``transport`` (the Zenoh session), ``operator_station`` and
``operator_status`` (the operator's side), ``robot_station`` (the robot's side and its safety loop),
``fault_proxy`` and ``rig`` (faults and two-process runs, for tests and the bench). Needs the ``[net]`` extra.
"""
