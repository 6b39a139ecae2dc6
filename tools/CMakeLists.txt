# tools: see the component's README
