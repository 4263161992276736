# Uneven surface: the direction of gravity varies (eq. 4) during evolution; validated in eq. 5-7.
name: uneven
evolution: uneven
validation: [flat, step, sin]
