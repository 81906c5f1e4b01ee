"""The HIL test rig: runs the plant and the daemon as separate processes on one CAN channel,
records the bus with can-utils, and summarises what crossed it."""
