# execute: see the component's README
