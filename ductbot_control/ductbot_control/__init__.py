"""ductbot_control: nominal model, references and tracking controllers (ROS-free core)."""
