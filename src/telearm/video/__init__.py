"""The robot's camera back to the operator: WebRTC (aiortc), signalled over the stations' Zenoh channel.

At the robot, ``camera`` makes the stamped track and ``server`` answers operators' offers with it; at the
operator, ``receiver`` offers, decodes and hands frames to sinks (``sinks``: a trace, a local page) and
``page_camera`` passes them on to a web page's own WebRTC connection. ``signalling`` holds the offer and
answer messages and their keys, ``ice`` the addresses a station may offer, ``loop_thread`` the asyncio
loop each side runs aiortc on, ``stamp`` the frame counter and capture time drawn into the picture.
"""
