"""The robot bus: Zenoh sessions carrying ROS 2 messages (CDR), so decision side and robot can live apart.

A robot is driven through Nav2's own ``NavigateToPose`` action, keyed the way zenoh-bridge-ros2dds maps a ROS 2
action server to Zenoh, each key under the robot's namespace (:mod:`~hredm.execution.bus.keys` lists them, and how
rmw_zenoh keys them instead).

One goal per task, named by a fresh UUID and never resent as a new goal: :class:`~.navigator.BusNavigator` is the
action client, :class:`~.action_server.RobotServer` the simulated robot as a Nav2 action server on the same keys, so
the simulated robot and a real one are interchangeable. **A stop always reaches the robot**: every goal that the
robot may still be driving is remembered until the robot reports it ended, and a cancel is retried until the robot
acknowledges it, through its absences and after the session that sent the goal has ended (only the Zenoh session's
end stops it).

By default a session is a peer on loopback: multicast scouting off, listening (if at all) on 127.0.0.1 only.
Endpoints are configurable to join a router network: ``hredm bus router`` runs a Zenoh router, and robots and
services connect to it as clients. A named robot's keys live under its name as ROS namespace (``robot1/...``) and
it holds the liveliness token ``hredm/robots/<name>/alive`` while it runs (``hredm robot announce`` holds it for a
real robot); :class:`~.directory.RobotDirectory` lists the live ones and tells the moment a token disappears.

Modules (import from them; this package re-exports nothing):

* :mod:`.keys`: the keys of the action, topics and liveliness tokens, ROS 2 name rules, and :class:`~.keys.RosLink`
  (ROS 2 names to Zenoh keys, for zenoh-bridge-ros2dds or rmw_zenoh).
* :mod:`.session`: :class:`~.session.BusConfig` (endpoints, namespace, TLS, users) and :func:`~.session.open_session`.
* :mod:`.navigator`: :class:`~.navigator.BusNavigator`, the ``NavigateToPose`` action client.
* :mod:`.action_server`: :class:`~.action_server.RobotServer`, the simulated robot as a Nav2 action server.
* :mod:`.speaker`: :class:`~.speaker.BusSpeaker` and how long a robot takes to say a sentence.
* :mod:`.directory`: :class:`~.directory.RobotDirectory`, the robots alive on the bus.
"""
