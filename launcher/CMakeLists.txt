# launcher: see the component's README
