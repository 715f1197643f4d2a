# Species preset for the swimmer node: ros2 run superhelix_ros swimmer_node --ros-args --params-file config/bacillus_rossius.yaml
# The 2-D -> 3-D minor-wavelength conversion of docs/model.md §6 is applied to the published inputs.
swimmer:
  ros__parameters:
    species: bacillus_rossius
    chirality: opposite
    model: sbt
