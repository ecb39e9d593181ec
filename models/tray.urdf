<?xml version="1.0"?>
<!-- palmflow tray (paper Table II): 1 kg, radius 0.228 m, plate 0.004 m thick, 0.022 m total
     height with the raised rim (rim wall 0.004 m thick), uniform density. Frame "tray": origin at
     the centre of the bounding cylinder (0.011 m above the bottom face), z along the plate
     normal (up when the tray lies flat). The COM is below the origin because the plate is at
     the bottom; the inertia arithmetic is in models/README.md. Collision: the bounding cylinder
     (bottom face at z = -0.011, rim top at z = +0.011, side at r = 0.228), as the paper's
     authors model the tray. A free body: the simulator gives it its floating pose. -->
<robot name="tray">
    <link name="tray">
        <inertial>
            <origin rpy="0 0 0" xyz="0 0 -0.0075113772455089834"/>
            <mass value="1.0"/>
            <inertia ixx="0.014712536896506383" ixy="0" ixz="0" iyy="0.014712536896506383" iyz="0" izz="0.029387142514970058"/>
        </inertial>
        <visual>
            <!-- plate -->
            <origin rpy="0 0 0" xyz="0 0 -0.009"/>
            <geometry>
                <cylinder radius="0.228" length="0.004"/>
            </geometry>
        </visual>
        <visual>
            <!-- rim (drawn as its outer cylinder) -->
            <origin rpy="0 0 0" xyz="0 0 0.002"/>
            <geometry>
                <cylinder radius="0.228" length="0.018"/>
            </geometry>
        </visual>
        <collision>
            <origin rpy="0 0 0" xyz="0 0 0"/>
            <geometry>
                <cylinder radius="0.228" length="0.022"/>
            </geometry>
        </collision>
    </link>
</robot>
