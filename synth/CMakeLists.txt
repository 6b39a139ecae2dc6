# synth: see the component's README
