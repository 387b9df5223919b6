"""The rollnoise ROS 2 nodes: each wires ROS to the pure logic beside this subpackage.

base         RollnoiseNode (parameters, hooks, diagnostics, summary) and run(), the entry point
simulator    streams rollnoise_core.timedomain.Simulator (pacing.py, stats.py, preparer.py)
spectra      running spectra beside the FD prediction (averaging.py)
detector     the reference monitoring algorithm on the stream (rollnoise_core.monitoring)
record       rosbag2/MCAP recorder of raw messages (bag/, stats.Intake)
replay       republishes a bag as if it were live (bag/)

Import a node module only as a program or after :func:`rollnoise_ros.rosenv.prepare`; each
node module calls :func:`rollnoise_ros.rosenv.start_node` itself before rclpy is imported.
"""
