# What the ROS 1 bridge read from its robot (vehicle/<i>/robot), sent on every /odom.
# Three clocks, never mixed: ROS time (the robot's header stamps), the wall clock of the
# bridge's host (CLOCK_REALTIME, like every stamp_ns of ours) and platform time t.
uint8 WATCHDOG_WAITING=0  # no command yet: cmd_vel is 0
uint8 WATCHDOG_ACTIVE=1   # cmd_vel follows the vehicle process
uint8 WATCHDOG_SILENT=2   # the vehicle process or the bus went quiet: cmd_vel is 0
uint8 WATCHDOG_ESTOP=3    # GCS e-stop (latched until START): cmd_vel is 0
uint16 vehicle            # index i
uint64 seq                # sequence number
int64 stamp_ns            # send time, wall clock [ns]
float64 t                 # platform time at send [s]; 0 before START
int64 odom_ros_ns         # header.stamp of the newest Odometry, ROS time [ns]
int64 odom_rx_ns          # when it reached the bridge, wall clock [ns]
float64 odom_p            # distance travelled along the line since the bridge started [m]
float64 odom_v            # twist.twist.linear.x [m/s]
int64 imu_ros_ns          # header.stamp of the newest Imu, ROS time [ns]; 0 if none yet
float64 imu_a             # linear_acceleration.x [m/s^2]; NaN if none yet
int64 scan_ros_ns         # header.stamp of the newest LaserScan, ROS time [ns]; 0 if none
int64 scan_rx_ns          # when it reached the bridge, wall clock [ns]; 0 if none
float64 range             # front-sector range [m]; NaN when no ray is valid
float64 gap               # range - lidar_offset: rear of the robot ahead to our front [m]
float64 cmd_v             # speed the bridge sends on cmd_vel now [m/s]
uint8 watchdog            # WATCHDOG_*
