# Instruments for playing a tune by ear (paper section 4.3): scene `xylophone` holds an 8-bar
# xylophone tuned C5..C6 on a wooden frame; scene `drums` a drum kit of five drums and a hi-hat.
# A bar's or drum's `label` (its pitch or name) is what `caver imitate` must infer from sound.
name: instruments
description: a xylophone (C5..C6) and a drum kit
budget_per_scene: 40

objects:
  xylophone:
    category: instrument
    parts:
      - {name: frame-left, shape: box, size: [0.03, 0.42, 0.02], offset: [-0.07, 0, 0.01], material: wood,
         appearance: {texture: wood, color: [0.35, 0.22, 0.12]}, acoustic: {model: bar}}
      - {name: frame-right, shape: box, size: [0.03, 0.42, 0.02], offset: [0.07, 0, 0.01], material: wood,
         appearance: {texture: wood, color: [0.35, 0.22, 0.12]}, acoustic: {model: bar}}
      - &bar {name: bar-C5, label: C5, shape: box, size: [0.17, 0.04, 0.018], offset: [0, -0.175, 0.029],
              material: wood, appearance: {texture: wood, color: [0.55, 0.25, 0.15]},
              acoustic: {model: xylophone_bar, pitch: C5}}
      - {<<: *bar, name: bar-D5, label: D5, size: [0.162, 0.04, 0.018], offset: [0, -0.125, 0.029],
         acoustic: {model: xylophone_bar, pitch: D5}}
      - {<<: *bar, name: bar-E5, label: E5, size: [0.154, 0.04, 0.018], offset: [0, -0.075, 0.029],
         acoustic: {model: xylophone_bar, pitch: E5}}
      - {<<: *bar, name: bar-F5, label: F5, size: [0.150, 0.04, 0.018], offset: [0, -0.025, 0.029],
         acoustic: {model: xylophone_bar, pitch: F5}}
      - {<<: *bar, name: bar-G5, label: G5, size: [0.142, 0.04, 0.018], offset: [0, 0.025, 0.029],
         acoustic: {model: xylophone_bar, pitch: G5}}
      - {<<: *bar, name: bar-A5, label: A5, size: [0.134, 0.04, 0.018], offset: [0, 0.075, 0.029],
         acoustic: {model: xylophone_bar, pitch: A5}}
      - {<<: *bar, name: bar-B5, label: B5, size: [0.127, 0.04, 0.018], offset: [0, 0.125, 0.029],
         acoustic: {model: xylophone_bar, pitch: B5}}
      - {<<: *bar, name: bar-C6, label: C6, size: [0.123, 0.04, 0.018], offset: [0, 0.175, 0.029],
         acoustic: {model: xylophone_bar, pitch: C6}}
  drum-kit:
    category: instrument
    parts:
      - &shell {name: kick-shell, shape: cylinder, size: [0.10, 0.08], offset: [0.10, 0, 0.04], material: wood,
                appearance: {texture: painted, color: [0.55, 0.1, 0.12]}, acoustic: {model: shell, thickness: 0.006}}
      - &head {name: kick, label: kick, shape: cylinder, size: [0.098, 0.004], offset: [0.10, 0, 0.082],
               material: plastic, appearance: {texture: matte, color: [0.93, 0.92, 0.88]},
               acoustic: {model: drum, drum: kick}}
      - {<<: *shell, name: snare-shell, size: [0.065, 0.05], offset: [-0.06, -0.18, 0.025]}
      - {<<: *head, name: snare, label: snare, size: [0.063, 0.004], offset: [-0.06, -0.18, 0.052],
         acoustic: {model: drum, drum: snare}}
      - {<<: *shell, name: tom-high-shell, size: [0.05, 0.06], offset: [-0.07, 0.0, 0.03]}
      - {<<: *head, name: tom-high, label: tom-high, size: [0.048, 0.004], offset: [-0.07, 0.0, 0.062],
         acoustic: {model: drum, drum: tom-high}}
      - {<<: *shell, name: tom-low-shell, size: [0.06, 0.07], offset: [-0.06, 0.17, 0.035]}
      - {<<: *head, name: tom-low, label: tom-low, size: [0.058, 0.004], offset: [-0.06, 0.17, 0.072],
         acoustic: {model: drum, drum: tom-low}}
      - {<<: *shell, name: floor-tom-shell, size: [0.075, 0.09], offset: [0.12, 0.23, 0.045]}
      - {<<: *head, name: floor-tom, label: floor-tom, size: [0.073, 0.004], offset: [0.12, 0.23, 0.092],
         acoustic: {model: drum, drum: floor-tom}}
      - {name: hihat-stand, shape: cylinder, size: [0.01, 0.08], offset: [0.12, -0.22, 0.04], material: steel,
         appearance: {texture: brushed-metal, color: [0.6, 0.6, 0.62]}, acoustic: {model: bar}}
      - {name: hihat, label: hihat, shape: cylinder, size: [0.07, 0.003], offset: [0.12, -0.22, 0.0815],
         material: steel, appearance: {texture: brushed-metal, color: [0.8, 0.65, 0.3]},
         acoustic: {model: drum, drum: hihat}}

scenes:
  - name: xylophone
    objects:
      - {object: xylophone, position: [0.50, 0.0]}
  - name: drums
    objects:
      - {object: drum-kit, position: [0.48, 0.0]}
