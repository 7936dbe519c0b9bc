"""The core: what every layer shares and nothing above it is needed for.

grid (the grid frame), maps (ROS map_server maps), scenario and config (the
scenario's sections and their loader), errors, backend (the one ti.init), robot
(the Burger's spec), geometry (angles), laser (REP 117 readings), reach (where a
robot fits) and gridgraph (path lengths through free cells).
"""
