# Defaults of the `record` node's parameters (episodes to MCAP bags), e.g.
#   ros2 run grasp_bag record --ros-args -p episodes:=eval -p env_namespaces:="[env0, env1]"
# Start it in the learner's namespace: it listens there for the learner's episode events and
# run manifest, and in each environment namespace for the topics below.
# The comment above a parameter is its description (`ros2 param describe /recorder NAME`), a
# `range:` line its allowed range (inclusive).
/**:
  ros__parameters:
    # Where bags go: a new directory <output_dir>/<bag_name> per recording.
    # "" = <run_dir>/bags, run_dir from the learner's run manifest (nothing is recorded before
    # the manifest arrives).
    output_dir: ""
    # Name of the bag directory; "" = record_<date>-<time>.
    bag_name: ""
    # Namespaces of the environments to record, as the learner's env_namespaces.
    env_namespaces: [""]
    # Topics of each environment, relative to its namespace; [] = every topic of an environment
    # namespace that the contract marks recorded (`python -m grasp_interface.contract` lists
    # them). Camera topics carry data only when the sim node runs with camera_rate > 0.
    topics: []
    # Which episodes: all, every_n (episodes 0, n, 2n, ... of each environment) or eval.
    episodes: all
    # range: 1..
    every_n: 10
    # Start a new file when one reaches this size (bytes) or holds this many episodes (0: never).
    # range: 0..
    max_file_bytes: 1073741824
    # range: 0..
    max_episodes_per_file: 0
    # Write buffered messages to disk at least this often (seconds): what a crash can lose.
    # range: 0.001..
    flush_period: 0.5
    # Take received messages this often (seconds): fewer wake-ups leave the CPU to training.
    # range: 0.0..
    take_period: 0.02
    # Close an ended episode after this long (seconds) if the environment's summary never comes.
    # range: 0.0..
    summary_timeout: 2.0
