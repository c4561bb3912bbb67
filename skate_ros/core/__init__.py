"""The science of skate_ros: models, filters, fits and analyses. Never imports rclpy."""
