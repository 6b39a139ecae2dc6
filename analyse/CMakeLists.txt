# analyse: see the component's README
