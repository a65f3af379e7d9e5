"""vs25 lab's front ends: the `vs25` command (headless) and the `vs25-lab` web app."""
