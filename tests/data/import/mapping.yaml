# what the sources cannot say: product identities and ESC wiring (and an acceleration limit)
modules:
  TJ1:
    name: timor_joint
    identifier: {type: joint, id: 21, size: medium, revision: 1}
    escs: chain
  concert_joint:
    identifier: {type: joint, id: 22, size: medium, revision: 1}
    escs: [{implemented: [0, 1], ports: {0: input, 1: output}}]
    acceleration: 8.0
  concert_link:
    identifier: {type: link, id: 23, size: medium, revision: 1}
    escs: chain
  concert_yaw:
    identifier: {type: joint, id: 24, size: medium, revision: 1}
    escs: chain
    acceleration: 6.0
sizes: {"80": medium, big: medium}
types: {default: emi, concert: emi, clamp: emi}
