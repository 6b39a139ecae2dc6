# plan: see the component's README
