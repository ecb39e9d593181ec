<?xml version="1.0"?>
<!-- palmflow wall of the tray rotation task (paper section VII-F / appendix X-B): one static box,
     0.8 x 0.02 x 0.7 m (x, y, z extents), standing on the floor (z in [0, 0.7]), spanning x in
     [0.15, 0.95] around the tray's x = 0.55, on the +y side (the side the task's initial tray
     offset y = +0.02 points to), with its face towards the robot at y = +0.3 m: 0.3 m to the side
     of the tray's target centre line y = 0 (0.072 m beyond the rim of a tray centred at y = 0).
     The root link "world" is the robot's world frame (panda_link0); the link "wall" has its
     origin at the box centre, axes aligned with world. -->
<robot name="wall">
    <link name="world"/>
    <link name="wall">
        <visual>
            <origin rpy="0 0 0" xyz="0 0 0"/>
            <geometry>
                <box size="0.8 0.02 0.7"/>
            </geometry>
        </visual>
        <collision>
            <origin rpy="0 0 0" xyz="0 0 0"/>
            <geometry>
                <box size="0.8 0.02 0.7"/>
            </geometry>
        </collision>
    </link>
    <joint name="wall_joint" type="fixed">
        <origin rpy="0 0 0" xyz="0.55 0.31 0.35"/>
        <parent link="world"/>
        <child link="wall"/>
    </joint>
</robot>
