# bench: see the component's README
