"""The live browser view (the ``view`` extra): the operator's skeleton, the robot posed by forward kinematics
of the commands sent, each arm's state, raw vs filtered plots; and the session scrubber (``telearm view``).

Modules: ``frame`` (one frame as a record), ``handoff`` (the pipe the loop never waits on), ``live`` (the view
process and the loop's side), ``process`` (the view process), ``scene`` (the viser scene), ``robot_pose``
(forward kinematics for drawing), ``page`` (the page, with the robot camera's slot), ``session`` (the scrubber).
Only ``scene`` and ``session`` import viser, so the rest works without the extra.
"""
