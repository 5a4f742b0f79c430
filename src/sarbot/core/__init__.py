"""Core types shared by every layer: messages, SE(2)/SE(3) transforms, occupancy grids, the Robot protocol."""
