# Trajectory-tracking errors and controller status (paper Eq. 16), one per odometry sample.

std_msgs/Header header       # stamp: time of the odometry sample; frame_id: base_link

float64 e_x_m                # longitudinal position error in the body frame [m]
float64 e_y_m                # lateral position error in the body frame [m]
float64 e_yaw_rad            # heading error phi_r - phi, wrapped to (-pi, pi] [rad]
float64 e_v_r_mps      # v_r - v_x: reference speed minus measured forward speed [m/s]
float64 e_v_c_mps      # v_c - v_x: velocity command minus measured forward speed [m/s]
float64 e_omega_c_radps  # omega_c - omega: yaw-rate command minus measured yaw rate [rad/s]
float64 v_c_mps            # velocity command v_c (Eq. 16 or 18) [m/s]
float64 omega_c_radps      # yaw-rate command omega_c (Eq. 16 or 18) [rad/s]
float64 icr_x_m              # ICR_x the controller's nominal model used [m]
string controller            # active controller: backstepping or pd_backstepping
bool saturated               # true if either side's torque was clipped to the limit
