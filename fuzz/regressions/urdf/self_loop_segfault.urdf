<robot name="self_loop">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <joint name="j1" type="continuous"><parent link="l2"/><child link="l1"/></joint>
  <joint name="j2" type="revolute"><parent link="l2"/><child link="l2"/>
    <limit effort="12" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="base"/><child link="l2"/>
    <limit effort="12" velocity="1"/></joint>
</robot>
