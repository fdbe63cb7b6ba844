"""guide_bringup: launch files and the middleware settings they give every node."""
