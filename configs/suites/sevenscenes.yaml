# 7-Scenes, the seven scenes at 640x480 (each scene's first sequence, seq-01).
name: sevenscenes
download: Microsoft's 7-Scenes (the per-scene .zip files and their seq-*.zip) unpacked to DATA/7scenes/<scene>/seq-01/
runs:
  - {scene: chess, setting: realtime, config: sevenscenes/redkitchen.yaml,
     data: 7scenes/chess, overrides: [data.width=640, data.height=480]}
  - {scene: chess, setting: accuracy, config: sevenscenes/redkitchen_accuracy.yaml,
     data: 7scenes/chess, overrides: [data.width=640, data.height=480]}
  - {scene: fire, setting: realtime, config: sevenscenes/redkitchen.yaml,
     data: 7scenes/fire, overrides: [data.width=640, data.height=480]}
  - {scene: fire, setting: accuracy, config: sevenscenes/redkitchen_accuracy.yaml,
     data: 7scenes/fire, overrides: [data.width=640, data.height=480]}
  - {scene: heads, setting: realtime, config: sevenscenes/redkitchen.yaml,
     data: 7scenes/heads, overrides: [data.width=640, data.height=480]}
  - {scene: heads, setting: accuracy, config: sevenscenes/redkitchen_accuracy.yaml,
     data: 7scenes/heads, overrides: [data.width=640, data.height=480]}
  - {scene: office, setting: realtime, config: sevenscenes/redkitchen.yaml,
     data: 7scenes/office, overrides: [data.width=640, data.height=480]}
  - {scene: office, setting: accuracy, config: sevenscenes/redkitchen_accuracy.yaml,
     data: 7scenes/office, overrides: [data.width=640, data.height=480]}
  - {scene: pumpkin, setting: realtime, config: sevenscenes/redkitchen.yaml,
     data: 7scenes/pumpkin, overrides: [data.width=640, data.height=480]}
  - {scene: pumpkin, setting: accuracy, config: sevenscenes/redkitchen_accuracy.yaml,
     data: 7scenes/pumpkin, overrides: [data.width=640, data.height=480]}
  - {scene: redkitchen, setting: realtime, config: sevenscenes/redkitchen.yaml,
     data: 7scenes/redkitchen, overrides: [data.width=640, data.height=480]}
  - {scene: redkitchen, setting: accuracy, config: sevenscenes/redkitchen_accuracy.yaml,
     data: 7scenes/redkitchen, overrides: [data.width=640, data.height=480]}
  - {scene: stairs, setting: realtime, config: sevenscenes/redkitchen.yaml,
     data: 7scenes/stairs, overrides: [data.width=640, data.height=480]}
  - {scene: stairs, setting: accuracy, config: sevenscenes/redkitchen_accuracy.yaml,
     data: 7scenes/stairs, overrides: [data.width=640, data.height=480]}
