# Species preset for the swimmer node: ros2 run superhelix_ros swimmer_node --ros-args --params-file config/megaselia_scalaris.yaml
# The 2-D -> 3-D minor-wavelength conversion of docs/model.md §6 is applied to the published inputs.
swimmer:
  ros__parameters:
    species: megaselia_scalaris
    chirality: opposite
    model: sbt
