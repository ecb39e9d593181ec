<?xml version="1.0"?>
<!-- palmflow supports of the tray retrieval task: two static boxes 0.4 x 0.02 x 0.048 m
     (x, y, z extents), spanning x in [0.6, 1.0], centred at y = +0.15 and -0.15, top faces at
     z = 0.474 m (so the tray of Table I, whose frame is 0.011 m above its bottom face, rests on
     them at z = 0.485). The root link "world" is the robot's world frame (panda_link0); each
     support link's origin is its box centre, axes aligned with world. -->
<robot name="supports">
    <link name="world"/>
    <link name="support_left">
        <visual>
            <origin rpy="0 0 0" xyz="0 0 0"/>
            <geometry>
                <box size="0.4 0.02 0.048"/>
            </geometry>
        </visual>
        <collision>
            <origin rpy="0 0 0" xyz="0 0 0"/>
            <geometry>
                <box size="0.4 0.02 0.048"/>
            </geometry>
        </collision>
    </link>
    <link name="support_right">
        <visual>
            <origin rpy="0 0 0" xyz="0 0 0"/>
            <geometry>
                <box size="0.4 0.02 0.048"/>
            </geometry>
        </visual>
        <collision>
            <origin rpy="0 0 0" xyz="0 0 0"/>
            <geometry>
                <box size="0.4 0.02 0.048"/>
            </geometry>
        </collision>
    </link>
    <joint name="support_left_joint" type="fixed">
        <origin rpy="0 0 0" xyz="0.8 0.15 0.45"/>
        <parent link="world"/>
        <child link="support_left"/>
    </joint>
    <joint name="support_right_joint" type="fixed">
        <origin rpy="0 0 0" xyz="0.8 -0.15 0.45"/>
        <parent link="world"/>
        <child link="support_right"/>
    </joint>
</robot>
