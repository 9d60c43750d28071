"""Publishes geometry_msgs/PointStamped X Y Z in FRAME on TOPIC at RATE Hz, stamped with the
current ROS time, until killed (a lab's skeleton tracker publishing in its camera frame).
Run with /usr/bin/python3: ros1_wrist_pub.py TOPIC FRAME X Y Z RATE."""
import sys

import rospy
from geometry_msgs.msg import PointStamped

topic, frame = sys.argv[1], sys.argv[2]
x, y, z, rate = (float(v) for v in sys.argv[3:7])

rospy.init_node("wrist_tracker", anonymous=True)
pub = rospy.Publisher(topic, PointStamped, queue_size=10, tcp_nodelay=True)
r = rospy.Rate(rate)
while not rospy.is_shutdown():
    msg = PointStamped()
    msg.header.stamp = rospy.Time.now()
    msg.header.frame_id = frame
    msg.point.x, msg.point.y, msg.point.z = x, y, z
    pub.publish(msg)
    r.sleep()
