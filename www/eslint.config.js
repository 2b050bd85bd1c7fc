// The page's JavaScript linter (`make lint`): ESLint's recommended rules, with
// the globals of where each file runs (the page, its workers, node for the
// tests). www/pkg is wasm-pack's output, not ours.
import js from '@eslint/js';
import globals from 'globals';

export default [
  { ignores: ['pkg/**', 'node_modules/**'] },
  js.configs.recommended,
  {
    files: ['**/*.js', '**/*.mjs'],
    languageOptions: { ecmaVersion: 2024, sourceType: 'module', globals: globals.browser },
    rules: {
      eqeqeq: ['error', 'always', { null: 'ignore' }],
      'prefer-const': 'error',
      'no-var': 'error',
    },
  },
  {
    files: ['*-worker.js'],
    languageOptions: { globals: globals.worker },
  },
  {
    files: ['tests/**/*.mjs', 'eslint.config.js'],
    // Node, with the page's globals for what runs in page.evaluate.
    languageOptions: { globals: { ...globals.node, ...globals.browser } },
  },
];
