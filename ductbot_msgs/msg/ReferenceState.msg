# One sample of the time-parameterised reference trajectory (REP 103, SI units, frame odom).
# Carries what the backstepping law (paper Eq. 16) needs: v_r, omega_r and their derivatives.

std_msgs/Header header   # stamp: trajectory start + the reference time t; frame_id: odom

float64 x_m              # reference position X_r [m]
float64 y_m              # reference position Y_r [m]
float64 yaw_rad          # reference heading phi_r [rad], counter-clockwise from +x
float64 v_mps            # reference forward (path) speed v_r [m/s]
float64 omega_radps      # reference yaw rate omega_r [rad/s]
float64 v_dot_mps2       # time derivative of v_r [m/s^2]
float64 omega_dot_radps2 # time derivative of omega_r [rad/s^2]
