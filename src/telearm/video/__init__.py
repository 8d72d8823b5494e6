"""The robot's camera back to the operator: WebRTC (aiortc), signalled over the stations' Zenoh channel.

``camera`` makes the robot's stamped track, ``signalling`` the offer/answer messages and their keys,
``ice`` keeps the candidates on the addresses a station may use, ``server`` answers operators at the robot,
``receiver`` offers and decodes at the operator and hands frames to sinks (``sinks``: a trace, an MJPEG
page). ``stamp`` draws and reads the frame counter and capture time in the picture.
"""
