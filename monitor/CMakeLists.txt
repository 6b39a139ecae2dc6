# monitor: see the component's README
