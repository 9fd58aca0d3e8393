<launch>
  <!-- The pipeline monitor: checks the message contracts between the nodes and reports
       counts on monitor/status. Included by the mission launch; runnable alone. -->
  <arg name="namespace" default="/"/>
  <group ns="$(arg namespace)">
    <node pkg="active_mvs" type="pipeline_monitor_node" name="pipeline_monitor" output="screen">
      <rosparam command="load" file="$(find active_mvs)/config/pipeline_monitor.yaml"/>
    </node>
  </group>
</launch>
