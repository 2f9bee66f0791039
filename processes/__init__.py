"""The six roles of one robot (docs/design.md §2), each a pure step wrapped by the ``cross`` node shell.

=================  ==========================================================================
``vision``         camera detections -> ``Percepts`` (Kalman-filtered ball, robots, goalposts in
                   the robot frame) and ``Head`` (track the ball, scan when it is lost)
``localization``   Monte-Carlo localization from goalposts and odometry -> ``Pose`` with spread
``decision``       strategy by name (``qcbr``, ``metric``, ``reactive``, ``goalie``,
                   ``defender``) and coordinator election -> ``Intent``
``planning``       ``Intent`` -> ``Motion``: qualitative/metric targets, obstacle avoidance,
                   approach, align and kick or pass
``control``        ``Motion`` -> ``Command`` within the gait limits; kick sequence; stand up
``communication``  this robot's ``TeamState`` on the team channel; :class:`TeamBoard` gathers
                   teammates'
=================  ==========================================================================

Run one as ``python -m processes.<role> --team blue --robot 1 --param strategy=qcbr
--param team_robots=[1,2] --zenoh-connect tcp/127.0.0.1:7447`` (or through a compose file).
"""
