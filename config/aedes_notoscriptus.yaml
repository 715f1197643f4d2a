# Species preset for the swimmer node: ros2 run superhelix_ros swimmer_node --ros-args --params-file config/aedes_notoscriptus.yaml
# The 2-D -> 3-D minor-wavelength conversion of docs/model.md §6 is applied to the published inputs.
swimmer:
  ros__parameters:
    species: aedes_notoscriptus
    chirality: opposite
    model: sbt
