"""Driving data: raw logs, ROS bag import, the rewards (eqs. 7-10) and goal-conditioned offline-RL datasets."""
